#!/usr/bin/env python3
"""summarize_behaviour.py SCENE_DIR SCENE [NOTE]: the summary.txt of one scene of scripts/same_behaviour.sh.

Reads motions.csv, validation.csv, report.json, eval.json, db_info.txt and the
*.time files in SCENE_DIR. Values are printed with repr() so that a before/after
diff of two summary.txt files shows any change in the last digit.
"""
import collections
import csv
import glob
import hashlib
import json
import os
import sys


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def find_dicts(obj, key, path=""):
    """Every (path, dict) in obj holding key."""
    if isinstance(obj, dict):
        if key in obj:
            yield path, obj
        for k, v in obj.items():
            yield from find_dicts(v, key, f"{path}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from find_dicts(v, key, f"{path}[{i}]")


def get(d, *keys, default="n/a"):
    for k in keys:
        if not isinstance(d, dict) or k not in d or d[k] is None:
            return default
        d = d[k]
    return d


def main():
    sdir, scene = sys.argv[1], sys.argv[2]
    note = sys.argv[3] if len(sys.argv) > 3 else ""
    out = []
    p = out.append
    p(f"scene {scene}")
    if note:
        p(f"note {note}")
    info = os.path.join(sdir, "db_info.txt")
    if os.path.exists(info):
        for line in open(info):
            p("db " + line.rstrip())

    # a. motions
    m = rows(os.path.join(sdir, "motions.csv"))
    p(f"motions_rows {len(m)}")
    p("motions_view_types " + " ".join(f"{k}:{v}" for k, v in sorted(collections.Counter(r.get('view_type', '?') for r in m).items())))
    p(f"motions_sha256 {sha256(os.path.join(sdir, 'motions.csv'))}")
    err = os.path.join(sdir, "relative_motions.out")
    if os.path.exists(err):
        p("relative_motions_stdout " + " | ".join(l.strip() for l in open(err) if l.strip()))

    # b. validation
    v = rows(os.path.join(sdir, "validation.csv"))
    p(f"validation_rows {len(v)}")
    if v and "valid" in v[0]:
        c = collections.Counter(r["valid"] for r in v)
        p(f"validation_valid {c.get('1', 0)} rejected {len(v) - c.get('1', 0)}")
    if v and "rejected_by" in v[0]:
        c = collections.Counter(r["rejected_by"] or "-" for r in v)
        p("validation_rejected_by " + " ".join(f"{k}:{n}" for k, n in sorted(c.items())))
    p(f"validation_sha256 {sha256(os.path.join(sdir, 'validation.csv'))}")
    fo = os.path.join(sdir, "filter_pairs.out")
    if os.path.exists(fo):
        for line in open(fo):
            if line.strip():
                p("filter_pairs_stdout " + line.rstrip())

    # c. mapper report
    rep = json.load(open(os.path.join(sdir, "report.json")))
    for path, d in find_dicts(rep, "lidar_from_rig_before"):
        p(f"extrinsic {path}")
        p(f"  lidar_from_rig_before {d.get('lidar_from_rig_before')!r}")
        p(f"  lidar_from_rig_after  {d.get('lidar_from_rig_after')!r}")
        p(f"  lidar_from_rig_change_m {d.get('lidar_from_rig_change_m')!r} change_deg {d.get('lidar_from_rig_change_deg')!r}")
        if "right_from_left_change_deg" in d:
            p(f"  right_from_left_change_deg {d.get('right_from_left_change_deg')!r}")
        if "rounds" in d:
            p(f"  rounds {len(d['rounds'])} final_costs {[r.get('final_cost') for r in d['rounds']]!r}")
    for path, d in find_dicts(rep, "num_models"):
        p(f"report {path} num_models {d['num_models']} stations_per_model {d.get('stations_per_model')!r}")
    for path, d in find_dicts(rep, "num_valid"):
        keys = [k for k in d if k.startswith("num_")]
        p(f"report {path} " + " ".join(f"{k}={d[k]}" for k in keys))
    for path, d in find_dicts(rep, "num_solved"):
        p(f"report {path} " + " ".join(f"{k}={d[k]}" for k in d if k.startswith("num_")))
    for path, d in find_dicts(rep, "num_points"):
        if "num_tracks" in d:
            p(f"report {path} num_tracks={d['num_tracks']} num_points={d['num_points']}")

    # model files
    for f in sorted(glob.glob(os.path.join(sdir, "sparse", "*", "*"))):
        if os.path.isfile(f):
            p(f"model_sha256 {os.path.relpath(f, sdir)} {sha256(f)}")

    # eval
    ev = json.load(open(os.path.join(sdir, "eval.json")))
    e = ev["models"][0] if isinstance(ev.get("models"), list) and ev["models"] else ev
    p(f"eval_registered {get(e, 'num_registered')} of {get(e, 'num_ground_truth_images')} (model images {get(e, 'num_model_images')})")
    p(f"eval_similarity_ate_rmse_m {get(e, 'similarity', 'ate_rmse_m')!r} ate_max_m {get(e, 'similarity', 'ate_max_m')!r}")
    p(f"eval_rigid_ate_rmse_m {get(e, 'rigid', 'ate_rmse_m')!r} ate_max_m {get(e, 'rigid', 'ate_max_m')!r}")
    p(f"eval_similarity_rotation_median_deg {get(e, 'similarity', 'rotation_median_deg')!r}")
    p(f"eval_scale {get(e, 'similarity', 'scale')!r} scale_error {get(e, 'similarity', 'scale_error')!r}")
    p(f"eval_wrong_registrations {get(e, 'num_wrong_registrations')}")
    p(f"eval_rig_lidar_from_rig_error {get(e, 'rig', 'lidar_from_rig')!r}")
    cams = get(e, 'rig', 'cam_from_rig', default=[])
    for c in cams if isinstance(cams, list) else []:
        p(f"eval_rig_cam_from_rig_error {c!r}")

    # timings
    for f in sorted(glob.glob(os.path.join(sdir, "*.time"))):
        last = open(f).read().split("\n")
        last = [l for l in last if l.strip()]
        if last:
            wall, rss = (last[-1].split() + ["?", "?"])[:2]
            p(f"time {os.path.basename(f)[:-5]} {wall} s wall, {rss} KB peak RSS")
    # OUT_DIR's own path -> "OUT", so that summaries of two runs diff cleanly
    out_dir = os.path.dirname(os.path.abspath(sdir))
    print("\n".join(line.replace(out_dir + "/", "OUT/") for line in out))


if __name__ == "__main__":
    main()
