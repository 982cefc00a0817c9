#!/usr/bin/env python3
"""List the longest function definitions in the .cc files of a colmap-lidar tree.

usage: longest_functions.py ROOT [--top N] [--all] [--dirs base,colmap_ext,...]

Scans every *.cc under the library folders of ROOT (default: every layer of
scripts/check_layers.sh that exists there, recursively;
files under a tests/ folder or named *_test.cc are skipped) with a brace-matching
scan: comments, string/char literals (raw strings too) and preprocessor lines are
blanked first (line numbers kept), then each '{' met at namespace or class scope
is classified by the text before it (namespace / class / function / other).
A function definition is a '{' whose header has a top-level '(...)' followed only
by qualifiers (const, noexcept, override, final, -> type) or a constructor
initialiser list. Lambdas, local classes etc. are part of their enclosing function.
Member functions defined inside a class in a .cc are named Class::member.

Columns: lines = closing-brace line - first line of the signature + 1,
body = closing-brace line - opening-brace line + 1, file:line of the signature.
Sorted by lines (desc), then file, then line, so output is deterministic and
can be diffed between two trees.
"""
import argparse
import os
import re
import sys

DEFAULT_DIRS = ["base", "colmap_ext", "lidar", "stereo_rig", "sfm", "eval", "datasets", "tools"]


def blank(text):
    """Replace comments, literals and preprocessor lines by spaces, keep newlines."""
    out = []
    i, n = 0, len(text)
    at_line_start = True
    while i < n:
        c = text[i]
        if at_line_start:
            # preprocessor directive (with backslash continuations)
            j = i
            while j < n and text[j] in " \t":
                j += 1
            if j < n and text[j] == "#":
                while i < n:
                    if text[i] == "\n":
                        if i > 0 and text[i - 1] == "\\":
                            out.append("\n")
                            i += 1
                            continue
                        break
                    out.append(" ")
                    i += 1
                continue
            at_line_start = False
        if c == "\n":
            out.append("\n")
            i += 1
            at_line_start = True
            continue
        if text.startswith("//", i):
            while i < n and text[i] != "\n":
                out.append(" ")
                i += 1
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join("\n" if ch == "\n" else " " for ch in text[i:j]))
            i = j
            continue
        m = re.match(r'(?:u8|u|U|L)?R"([^()\\ ]{0,16})\(', text[i:i + 40])
        if m and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            end = text.find(")" + m.group(1) + '"', i + m.end())
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append('"' + "".join("\n" if ch == "\n" else " " for ch in text[i + 1:j - 1]) + '"')
            i = j
            continue
        if c == '"' or (c == "'" and not (i > 0 and text[i - 1].isalnum())):
            # char literal: not a digit separator like 1'000'000
            q = c
            j = i + 1
            while j < n and text[j] != q and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(q + " " * (j - i - 2) + q if j - i >= 2 else q)
            i = j
            continue
        out.append(c)
        i += 1
    return "".join(out)


QUALIFIERS = re.compile(
    r"^(\s*(const|noexcept(\s*\([^()]*\))?|override|final|volatile|&|&&|"
    r"->\s*[\w:<>,\s\*&]+?|throw\s*\([^()]*\)))*\s*$")


def top_level_parens(header):
    """(start, end) index pairs of the depth-0 (...) groups in header."""
    groups, depth, start = [], 0, None
    for k, ch in enumerate(header):
        if ch == "(":
            if depth == 0:
                start = k
            depth += 1
        elif ch == ")":
            depth -= 1
            if depth == 0 and start is not None:
                groups.append((start, k))
            if depth < 0:
                return None
    return groups if depth == 0 else None


NAME_RE = re.compile(r"((?:[A-Za-z_]\w*\s*(?:<[^;{}()]*?>)?\s*::\s*)*"
                     r"(?:operator\s*(?:\(\s*\)|[^\s(\w][^\s(]*|\w[\w\s:<>*&]*?)|~?\s*[A-Za-z_]\w*))\s*$")


def classify(header):
    """Return ('namespace'|'class'|'function'|'other', name)."""
    h = " ".join(header.split())
    if re.search(r"\bnamespace\b", h) or re.fullmatch(r'extern\s*"\s*"', h) or h == "extern":
        return "namespace", None
    groups = top_level_parens(h)
    no_parens = groups == [] or groups is None
    m = re.match(r"^(template\s*<.*>\s*)?(class|struct|union)\b\s*(?:\[\[[^\]]*\]\]\s*)?"
                 r"(?:alignas\s*\([^)]*\)\s*)?([A-Za-z_][\w:]*)?", h)
    if m and (no_parens or "(" not in h.split(":")[0]):
        return "class", m.group(3) or "<anon>"
    if re.match(r"^(template\s*<.*>\s*)?enum\b", h):
        return "other", None
    if not groups:
        return "other", None
    # '=' at depth 0 before the first '(' -> variable initialiser / lambda
    first = groups[0][0]
    if re.search(r"(?<![=!<>])=(?!=)", h[:first]) and "operator" not in h[:first]:
        return "other", None
    # operator() : the first group is the operator's name
    gi = 0
    if re.search(r"\boperator\s*$", h[:groups[0][0]]) and h[groups[0][0]:groups[0][1] + 1].replace(" ", "") == "()" \
            and len(groups) > 1:
        gi = 1
    params_end = groups[gi][1]
    tail = h[params_end + 1:]
    is_function = False
    if QUALIFIERS.match(tail):
        is_function = True
    elif re.match(r"^\s*(const\s*|noexcept\s*|override\s*|final\s*)*:", tail):
        is_function = True  # constructor with initialiser list
    elif re.match(r"^\s*(const\s*|noexcept\s*)*->", tail):
        is_function = True
    if not is_function:
        return "other", None
    before = h[:groups[gi][0]] if gi == 0 else h[:groups[0][0]] + "()"
    before = before.rstrip()
    nm = NAME_RE.search(before)
    name = re.sub(r"\s+", "", nm.group(1)) if nm else before.split()[-1] if before.split() else "?"
    if name.startswith("operator") or "::operator" in name:
        name = re.sub(r"operator", "operator ", name, count=1).replace("operator ", "operator")
    return "function", name


def scan(text):
    """Yield (name, sig_line, open_line, close_line) for function definitions."""
    clean = blank(text)
    line_of = []
    ln = 1
    for ch in clean:
        line_of.append(ln)
        if ch == "\n":
            ln += 1
    line_of.append(ln)

    results = []
    stack = []  # (kind, name)
    header_start = 0
    i, n = 0, len(clean)

    def matching_brace(k):
        depth = 0
        while k < n:
            if clean[k] == "{":
                depth += 1
            elif clean[k] == "}":
                depth -= 1
                if depth == 0:
                    return k
            k += 1
        return n - 1

    while i < n:
        ch = clean[i]
        if ch == ";":
            header_start = i + 1
        elif ch == "}":
            if stack:
                stack.pop()
            header_start = i + 1
        elif ch == "{":
            header = clean[header_start:i]
            # access specifiers inside classes: "public:" etc.
            header = re.sub(r"^\s*(public|private|protected)\s*:", lambda m_: " " * len(m_.group(0)), header)
            hs = " ".join(header.split())
            # brace initialiser inside a constructor's initialiser list: x_{a}
            if re.search(r"\)\s*(noexcept\s*)?:[^;]*$", hs) and re.search(r"[\w>]\s*$", hs) \
                    and not re.search(r"\)\s*(const\s*)?(noexcept\s*)?$", hs):
                top = classify(header)[0]
                if top != "class":
                    i = matching_brace(i) + 1
                    continue
            kind, name = classify(header)
            if kind == "function":
                close = matching_brace(i)
                # signature start: first non-blank char of the header
                k = header_start
                while k < i and clean[k].isspace():
                    k += 1
                cls = [nm for kd, nm in stack if kd == "class"]
                full = "::".join(cls + [name]) if cls else name
                results.append((full, line_of[k], line_of[i], line_of[close]))
                i = close + 1
                header_start = i
                continue
            if kind in ("namespace", "class"):
                stack.append((kind, name))
                header_start = i + 1
            else:
                # initialiser / enum / lambda at namespace scope: skip it whole
                close = matching_brace(i)
                i = close + 1
                continue
        i += 1
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("root")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--all", action="store_true", help="list every function, not only the top N")
    ap.add_argument("--dirs", default=",".join(DEFAULT_DIRS))
    args = ap.parse_args()

    rows = []
    nfiles = 0
    for d in args.dirs.split(","):
        base = os.path.join(args.root, d)
        if not os.path.isdir(base):
            print(f"warning: {base} is not a folder", file=sys.stderr)
            continue
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames[:] = sorted(x for x in dirnames if x not in ("tests", "test", "build"))
            for f in sorted(filenames):
                if not f.endswith(".cc") or f.endswith("_test.cc"):
                    continue
                path = os.path.join(dirpath, f)
                rel = os.path.relpath(path, args.root)
                with open(path, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
                nfiles += 1
                for name, sig, opn, close in scan(text):
                    rows.append((close - sig + 1, close - opn + 1, rel, sig, name))
    rows.sort(key=lambda r: (-r[0], r[2], r[3]))
    total = len(rows)
    shown = rows if args.all else rows[:args.top]
    print(f"# {nfiles} .cc files, {total} function definitions under {args.root} ({args.dirs})")
    print(f"# {'rank':>4} {'lines':>5} {'body':>5}  file:line  function")
    for k, (lines, body, rel, sig, name) in enumerate(shown, 1):
        print(f"  {k:>4} {lines:>5} {body:>5}  {rel}:{sig}  {name}")


if __name__ == "__main__":
    main()
