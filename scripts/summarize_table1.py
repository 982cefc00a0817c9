#!/usr/bin/env python3
"""Summary of colmap_lidar_eval_validation reports (--output_path JSON).

    python3 scripts/summarize_table1.py REPORT.json [REPORT.json ...]

For each report: solved motions, wrong ones (the report's labels: more than
2 deg or 0.1 m from the truth) and their share, the Table I rows, the
consecutive station pairs (i, i + 1, and the last with the first on a loop)
and how many of their correct motions each method rejects, and the wrong
motions by kind (rotation error about 0, 90 or 180 deg; for about 0, the
translation error rounded to 0.5 m).
"""
import collections
import json
import os
import sys


def percent(x):
    return "n/a" if x is None else f"{100 * x:.2f}%"


def summarize(path):
    report = json.load(open(path))
    motions = report["motions"]
    wrong = sum(m["outlier"] for m in motions)
    print(f"== {path}")
    print(f"solved {len(motions)}, wrong {wrong} ({100.0 * wrong / max(len(motions), 1):.1f}%)")
    for method in report["methods"]:
        print(f"  {method['method']:11s} [{method['true_negatives']}, {method['false_positives']}; "
              f"{method['false_negatives']}, {method['true_positives']}]  "
              f"recall {percent(method['recall'])}  precision {percent(method['precision'])}")
    num_stations = 1 + max(max(int(m["station_i"]), int(m["station_j"])) for m in motions)
    synth = os.path.join(report["ground_truth_path"], "synth.json")
    looped = False
    if os.path.exists(synth):
        info = json.load(open(synth))
        num_stations = info["num_stations"]
        looped = info["trajectory"] != "corridor"

    def consecutive(m):
        d = abs(int(m["station_i"]) - int(m["station_j"]))
        return d == 1 or (looped and d == num_stations - 1)

    neighbours = [m for m in motions if consecutive(m)]
    correct = [m for m in neighbours if not m["outlier"]]
    print(f"  consecutive pairs: {len(neighbours)} solved, {len(correct)} correct")
    for name in [method["method"] for method in report["methods"]]:
        rejected = sum(m["rejected"][name] for m in correct)
        kept_wrong = sum(1 for m in motions if m["outlier"] and not m["rejected"][name])
        print(f"    {name:11s} rejects {rejected} correct consecutive; keeps {kept_wrong} wrong")
    kinds = collections.Counter()
    for m in motions:
        if not m["outlier"]:
            continue
        rotation, translation = m["rotation_error_deg"], m["translation_error_m"]
        if rotation < 5:
            kinds[f"rotation < 5 deg, translation {round(translation / 0.5) * 0.5:.1f} m"] += 1
        elif abs(rotation - 90) < 10:
            kinds["rotation 80-100 deg"] += 1
        elif abs(rotation - 180) < 10:
            kinds["rotation 170-180 deg"] += 1
        else:
            kinds["rotation other"] += 1
    print("  wrong motions by kind:")
    for kind, count in sorted(kinds.items()):
        print(f"    {kind}: {count}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        sys.exit(2)
    for report_path in sys.argv[1:]:
        summarize(report_path)
