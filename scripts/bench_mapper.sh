#!/usr/bin/env bash
# COLMAP's incremental mapper, COLMAP's rig bundle adjustment and
# colmap_lidar_mapper on the same COLMAP database, timed and scored against
# the ground truth; one Markdown table (WORK_DIR/table.md).
#
#   bash scripts/bench_mapper.sh DATASET [WORK_DIR]
#
# DATASET is in the project's layout (images/{left,right}/, lidar/, rig.json,
# ground_truth/) with a database after feature extraction and matching
# (DATASET/database.db, or DATABASE=path). The input database is never
# written: every variant runs on its own copy (WORK_DIR/<variant>/database.db,
# copied afresh before each repetition).
#
# Steps, each run REPEAT times (wall time = median over the repetitions, max
# RSS = largest over them; accuracy = of the first repetition):
#   1. colmap_mapper:       colmap mapper (QT_QPA_PLATFORM=offscreen, intrinsics
#                           fixed: --Mapper.ba_refine_focal_length 0
#                           --Mapper.ba_refine_principal_point 0
#                           --Mapper.ba_refine_extra_params 0)
#   2. colmap_rig_ba:       colmap rig_bundle_adjuster on the largest model of
#                           step 1 (first repetition), with a COLMAP 3.8 rig
#                           config written from DATASET/rig.json (ref camera =
#                           the ref_sensor's camera id in the database, the
#                           others with rel_qvec / rel_tvec = cam_from_rig),
#                           --estimate_rig_relative_poses 0
#                           --RigBundleAdjustment.refine_relative_poses 0, no
#                           intrinsics refined. A failure is reported in the
#                           table and the script carries on.
#   3. colmap_lidar_mapper: build/tools/colmap_lidar_mapper (no subcommand)
#                           --database_path --image_path --lidar_path
#                           --rig_config --output_path
# then colmap_lidar_eval on each output (the folder of numbered models for 1
# and 3, the adjusted model for 2): registered images (distinct), models,
# wrong registrations, similarity ATE RMSE, rotation median and scale error
# of the largest model.
#
# Settings from the environment (defaults in brackets): DATABASE
# [DATASET/database.db], REPEAT [1] (repetitions of each timed step),
# RIG_BA [1] (0: skip step 2), COLMAP [colmap] (the COLMAP 3.8 program),
# COLMAP_MAPPER_OPTIONS [] (extra options for colmap mapper, e.g.
# "--Mapper.init_min_tri_angle 2" on forward motion), RIG_BA_OPTIONS []
# (extra options for colmap rig_bundle_adjuster), LIDAR_MAPPER_OPTIONS []
# (extra options for colmap_lidar_mapper), BUILD_DIR [build].
# WORK_DIR defaults to /tmp/colmap_lidar_bench_mapper; the script replaces
# only its own subfolders there (colmap_mapper/, colmap_rig_ba/,
# colmap_lidar_mapper/) and writes table.md, runs.tsv and the evaluations.
# Needs python3 (JSON and SQLite reading); /usr/bin/time for max RSS
# (optional).
set -euo pipefail

die() { echo "bench_mapper: $*" >&2; exit 1; }

if [ $# -lt 1 ] || [ $# -gt 2 ]; then
  echo "usage: bash scripts/bench_mapper.sh DATASET [WORK_DIR]   (env: DATABASE, REPEAT, RIG_BA, ...)" >&2
  exit 2
fi
# Absolute paths before leaving the caller's directory.
DATA=$(realpath -m -- "$1")
WORK=$(realpath -m -- "${2:-/tmp/colmap_lidar_bench_mapper}")
DATABASE=$(realpath -m -- "${DATABASE:-$DATA/database.db}")
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
TOOLS=$(realpath -m -- "$BUILD_DIR/tools")
REPEAT=${REPEAT:-1}
RIG_BA=${RIG_BA:-1}
COLMAP=${COLMAP:-colmap}
COLMAP_MAPPER_OPTIONS=${COLMAP_MAPPER_OPTIONS:-}
RIG_BA_OPTIONS=${RIG_BA_OPTIONS:-}
LIDAR_MAPPER_OPTIONS=${LIDAR_MAPPER_OPTIONS:-}
export QT_QPA_PLATFORM=offscreen

# --- inputs --------------------------------------------------------------
[ -d "$DATA" ] || die "$DATA is not a folder"
if [ ! -d "$DATA/images/left" ] || [ ! -d "$DATA/images/right" ]; then
  die "$DATA has no images/left and images/right (dataset layout: docs/DATASET_FORMAT.md)"
fi
[ -d "$DATA/ground_truth" ] || die "$DATA has no ground_truth/: nothing to score the models against"
[ -f "$DATA/rig.json" ] || die "$DATA has no rig.json"
[ -d "$DATA/lidar" ] || die "$DATA has no lidar/ (scans for colmap_lidar_mapper)"
[ -f "$DATABASE" ] || die "no database at $DATABASE (run colmap_lidar_mapper extract_and_match --dataset_path $DATA first, or set DATABASE=path)"
[ "$(head -c 15 "$DATABASE")" = "SQLite format 3" ] || die "$DATABASE is not an SQLite database"
case "$REPEAT" in '' | *[!0-9]* | 0) die "REPEAT must be a positive integer, not '$REPEAT'" ;; esac
case "$WORK" in "$DATA" | "$DATA"/images* | "$DATA"/ground_truth* | "$DATA"/lidar*)
  die "WORK_DIR $WORK would mix outputs with the dataset's inputs; pick another folder" ;;
esac

# --- tools ---------------------------------------------------------------
command -v "$COLMAP" > /dev/null || die "'$COLMAP' (COLMAP 3.8) is not installed; run scripts/install_deps.sh"
for tool in colmap_lidar_mapper colmap_lidar_eval; do
  [ -x "$TOOLS/$tool" ] || die "$TOOLS/$tool is missing; run scripts/build.sh first"
done
command -v python3 > /dev/null || die "python3 is missing (reads the JSON reports and the database)"
TIME_BIN=""
if [ -x /usr/bin/time ]; then TIME_BIN=/usr/bin/time; else
  echo "bench_mapper: /usr/bin/time not found (Debian package 'time'): no max RSS" >&2
fi

mkdir -p "$WORK"
step() { echo "== $* ($(date +%H:%M:%S))"; }
RUNS="$WORK/runs.tsv"
printf 'variant\trun\twall_s\tmax_rss_kb\texit\n' > "$RUNS"

# copy_database DST: a copy of the input database (with its WAL or journal
# when they hold data, so the copy sees every committed row); the input is
# only read.
copy_database() {
  rm -f "$1" "$1-wal" "$1-shm" "$1-journal"
  cp "$DATABASE" "$1"
  local ext
  for ext in wal journal; do
    if [ -s "$DATABASE-$ext" ]; then cp "$DATABASE-$ext" "$1-$ext"; fi
  done
}

# run_timed VARIANT RUN LOG COMMAND...: runs COMMAND (stdout and stderr to
# LOG), appends its wall time, max RSS and exit status to runs.tsv, returns
# its exit status.
run_timed() {
  local variant=$1 run=$2 log=$3
  shift 3
  local t0 t1 wall rc=0 rss=""
  t0=$(date +%s.%N)
  if [ -n "$TIME_BIN" ]; then
    "$TIME_BIN" -f "%M" -o "$log.rss" "$@" > "$log" 2>&1 || rc=$?
    rss=$(tail -n 1 "$log.rss" 2> /dev/null || true)
    case "$rss" in '' | *[!0-9]*) rss="" ;; esac
  else
    "$@" > "$log" 2>&1 || rc=$?
  fi
  t1=$(date +%s.%N)
  wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
  printf '%s\t%s\t%s\t%s\t%s\n' "$variant" "$run" "$wall" "$rss" "$rc" >> "$RUNS"
  echo "   run $run/$REPEAT: $wall s${rss:+, max RSS $((rss / 1024)) MiB}, exit $rc"
  return "$rc"
}

# model_images MODEL: number of images of a sparse model (0 if unreadable).
model_images() {
  "$TOOLS/colmap_lidar_mapper" model_info --input_path "$1" 2> /dev/null \
    | python3 -c 'import json, sys; print(json.load(sys.stdin)["num_images"])' 2> /dev/null || echo 0
}

# evaluate VARIANT MODEL_PATH: colmap_lidar_eval into WORK/VARIANT/eval.{txt,json}.
evaluate() {
  if "$TOOLS/colmap_lidar_eval" --model_path "$2" --ground_truth_path "$DATA/ground_truth" \
    --output_path "$WORK/$1/eval.json" > "$WORK/$1/eval.txt" 2>&1; then
    echo "   evaluation: $WORK/$1/eval.txt"
  else
    echo "   colmap_lidar_eval failed on $2, see $WORK/$1/eval.txt" >&2
    rm -f "$WORK/$1/eval.json"
  fi
}

echo "bench_mapper: dataset $DATA, database $DATABASE, REPEAT=$REPEAT, work $WORK ($(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))"
# --- 1. colmap mapper ----------------------------------------------------
V1="$WORK/colmap_mapper"
rm -rf "$V1"
mkdir -p "$V1"
step "1. colmap mapper (intrinsics fixed) x$REPEAT"
for run in $(seq 1 "$REPEAT"); do
  copy_database "$V1/database.db"
  if [ "$run" = 1 ]; then  # counts of the copy, so that the input is only read by cp
    "$TOOLS/colmap_lidar_mapper" database_info --database_path "$V1/database.db" \
      > "$WORK/database_info.json" 2> /dev/null || echo "   (database_info could not read the copy)" >&2
  fi
  mkdir -p "$V1/sparse_run$run"
  # shellcheck disable=SC2086
  run_timed colmap_mapper "$run" "$V1/mapper_run$run.log" \
    "$COLMAP" mapper --database_path "$V1/database.db" --image_path "$DATA/images" \
    --output_path "$V1/sparse_run$run" \
    --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0 \
    --Mapper.ba_refine_extra_params 0 $COLMAP_MAPPER_OPTIONS \
    || echo "   colmap mapper failed (run $run), see $V1/mapper_run$run.log" >&2
done
# The models of the first repetition are the ones scored (and adjusted in 2).
largest=""
largest_images=0
num_models=0
for model in "$V1"/sparse_run1/*/; do
  [ -f "$model/images.bin" ] || [ -f "$model/images.txt" ] || continue
  num_models=$((num_models + 1))
  n=$(model_images "$model")
  echo "   model $(basename "$model"): $n images"
  if [ "$n" -gt "$largest_images" ]; then largest=${model%/}; largest_images=$n; fi
done
if [ "$num_models" -gt 0 ]; then
  echo "   largest model: $largest ($largest_images images)"
  evaluate colmap_mapper "$V1/sparse_run1"
else
  echo "   colmap mapper wrote no model" >&2
fi

# --- 2. colmap rig_bundle_adjuster ---------------------------------------
V2="$WORK/colmap_rig_ba"
rm -rf "$V2"
mkdir -p "$V2"
RIG_BA_STATUS=""
if [ "$RIG_BA" != 1 ]; then
  RIG_BA_STATUS="skipped (RIG_BA=$RIG_BA)"
elif [ -z "$largest" ]; then
  RIG_BA_STATUS="skipped: colmap mapper wrote no model"
else
  step "2. colmap rig_bundle_adjuster on $(basename "$largest") (rig kept rigid, intrinsics fixed) x$REPEAT"
  # COLMAP 3.8's rig config: camera ids from the database copy of step 1.
  if ! python3 - "$DATA/rig.json" "$V1/database.db" "$V2/rig_config_colmap38.json" > "$V2/rig_config.log" 2>&1 << 'EOF'
import json, sqlite3, sys

rig_path, db_path, out_path = sys.argv[1:4]
rigs = json.load(open(rig_path))
db = sqlite3.connect("file:" + db_path + "?mode=ro", uri=True)
out = []
for rig in rigs:
    cameras, ref_id = [], None
    for cam in rig["cameras"]:
        prefix = cam["image_prefix"]
        ids = sorted({row[0] for row in db.execute(
            "SELECT camera_id FROM images WHERE substr(name, 1, ?) = ?", (len(prefix), prefix))})
        if len(ids) != 1:
            sys.exit("images named %s* have camera ids %s in the database; need exactly one" % (prefix, ids))
        if cam.get("ref_sensor", False):
            ref_id, qvec, tvec = ids[0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        else:
            if "cam_from_rig_rotation" not in cam or "cam_from_rig_translation" not in cam:
                sys.exit("camera %s of %s has no cam_from_rig; the rig cannot be kept rigid" % (prefix, rig_path))
            qvec, tvec = cam["cam_from_rig_rotation"], cam["cam_from_rig_translation"]
        cameras.append({"camera_id": ids[0], "image_prefix": prefix, "rel_qvec": qvec, "rel_tvec": tvec})
    if ref_id is None:
        sys.exit("no camera of %s has \"ref_sensor\": true" % rig_path)
    out.append({"ref_camera_id": ref_id, "cameras": cameras})
json.dump(out, open(out_path, "w"), indent=2)
print(json.dumps(out))
EOF
  then
    RIG_BA_STATUS="failed: no rig config ($(tail -n 1 "$V2/rig_config.log"))"
    echo "   could not write the rig config: $(tail -n 1 "$V2/rig_config.log")" >&2
  else
    echo "   rig config (COLMAP 3.8): $V2/rig_config_colmap38.json"
    for run in $(seq 1 "$REPEAT"); do
      rm -rf "$V2/model_run$run"
      mkdir -p "$V2/model_run$run"
      # shellcheck disable=SC2086
      if ! run_timed colmap_rig_ba "$run" "$V2/rig_ba_run$run.log" \
        "$COLMAP" rig_bundle_adjuster --input_path "$largest" --output_path "$V2/model_run$run" \
        --rig_config_path "$V2/rig_config_colmap38.json" \
        --estimate_rig_relative_poses 0 --RigBundleAdjustment.refine_relative_poses 0 \
        --BundleAdjustment.refine_focal_length 0 --BundleAdjustment.refine_principal_point 0 \
        --BundleAdjustment.refine_extra_params 0 $RIG_BA_OPTIONS; then
        RIG_BA_STATUS="failed (exit $(tail -n 1 "$RUNS" | cut -f5), see colmap_rig_ba/rig_ba_run$run.log)"
        echo "   colmap rig_bundle_adjuster failed: $(grep -m1 -E 'Check failed|ERROR|error' "$V2/rig_ba_run$run.log" || tail -n 1 "$V2/rig_ba_run$run.log")" >&2
        echo "   carrying on without it" >&2
        break
      fi
    done
    if [ -z "$RIG_BA_STATUS" ]; then
      if [ -f "$V2/model_run1/images.bin" ] || [ -f "$V2/model_run1/images.txt" ]; then
        grep -E '^(Cameras|Snapshots):' "$V2/rig_ba_run1.log" | sed 's/^/   /' || true
        evaluate colmap_rig_ba "$V2/model_run1"
      else
        RIG_BA_STATUS="failed: no model written"
        echo "   colmap rig_bundle_adjuster exited 0 but wrote no model" >&2
      fi
    fi
  fi
fi
[ -z "$RIG_BA_STATUS" ] || echo "   rig bundle adjustment: $RIG_BA_STATUS"

# --- 3. colmap_lidar_mapper ----------------------------------------------
V3="$WORK/colmap_lidar_mapper"
rm -rf "$V3"
mkdir -p "$V3"
step "3. colmap_lidar_mapper x$REPEAT"
for run in $(seq 1 "$REPEAT"); do
  copy_database "$V3/database.db"
  rm -rf "$V3/sparse_run$run"
  # shellcheck disable=SC2086
  run_timed colmap_lidar_mapper "$run" "$V3/mapper_run$run.log" \
    "$TOOLS/colmap_lidar_mapper" --database_path "$V3/database.db" --image_path "$DATA/images" \
    --lidar_path "$DATA/lidar" --rig_config "$DATA/rig.json" --output_path "$V3/sparse_run$run" \
    $LIDAR_MAPPER_OPTIONS \
    || echo "   colmap_lidar_mapper failed (run $run): $(tail -n 1 "$V3/mapper_run$run.log")" >&2
done
if [ -d "$V3/sparse_run1/0" ]; then
  evaluate colmap_lidar_mapper "$V3/sparse_run1"
else
  echo "   colmap_lidar_mapper wrote no model" >&2
fi

# --- table ---------------------------------------------------------------
step "table"
python3 - "$WORK" "$RUNS" "$REPEAT" "$RIG_BA_STATUS" "$DATA" "$DATABASE" << 'EOF' | tee "$WORK/table.md"
import json, os, statistics, sys

work, runs_path, repeat, rig_ba_status, data, database = sys.argv[1:7]
repeat = int(repeat)
runs = {}
for line in open(runs_path).read().splitlines()[1:]:
    variant, run, wall, rss, rc = line.split("\t")
    runs.setdefault(variant, []).append((float(wall), int(rss) if rss else None, int(rc)))

def timing(variant):
    r = runs.get(variant, [])
    if not r:
        return None, None, []
    walls = [w for w, _, _ in r]
    rss = [m for _, m, _ in r if m is not None]
    return statistics.median(walls), (max(rss) / 1024.0 if rss else None), r

def load_eval(variant):
    path = os.path.join(work, variant, "eval.json")
    if not os.path.exists(path):
        return None
    d = json.load(open(path))
    models = d.get("models", [d])  # a folder of models, or one model
    total = d.get("num_ground_truth_images")
    distinct = d.get("num_distinct_registered", d.get("num_registered"))
    largest = max(models, key=lambda m: m.get("num_registered", 0)) if models else None
    return {"total": total, "distinct": distinct, "models": d.get("num_models", len(models)),
            "wrong": d.get("num_wrong_registrations"), "largest": largest}

def fmt(x, spec):
    return "n/a" if x is None else format(x, spec)

names = {
    "colmap_mapper": "COLMAP 3.8 `mapper`",
    "colmap_rig_ba": "COLMAP 3.8 `mapper` + `rig_bundle_adjuster` (largest model)",
    "colmap_lidar_mapper": "`colmap_lidar_mapper`",
}
header = ("| variant | registered (distinct) / total | models | wrong registrations "
          "| similarity ATE RMSE [mm] (largest model) | rotation median [deg] "
          "| scale error \\|s - 1\\| (s) | wall time [s] | max RSS [MiB] | COLMAP mapper time / ours |")
rows = [header, "|" + " --- |" * 10]
colmap_time = timing("colmap_mapper")[0]
notes = []
for variant in ("colmap_mapper", "colmap_rig_ba", "colmap_lidar_mapper"):
    wall, rss, r = timing(variant)
    ev = load_eval(variant)
    failed_runs = [i + 1 for i, (_, _, rc) in enumerate(r) if rc != 0]
    if variant == "colmap_rig_ba" and rig_ba_status:
        status = rig_ba_status
    elif ev is None:
        status = "no model" if not failed_runs else "failed (exit %d)" % r[failed_runs[0] - 1][2]
    else:
        status = None
    cells = [names[variant]]
    if status is not None:
        cells += [status] + ["-"] * 5
    else:
        m = ev["largest"]
        sim = m.get("similarity") if m else None
        cells += ["%s / %s" % (ev["distinct"], ev["total"]), str(ev["models"]), str(ev["wrong"])]
        if sim:
            cells += [fmt(sim["ate_rmse_m"] * 1000.0, ".2f"), fmt(sim["rotation_median_deg"], ".4f"),
                      "%s (%s)" % (fmt(sim["scale_error"], ".6f"), fmt(sim["scale"], ".6f"))]
        else:
            cells += ["no alignment"] * 3
    time_cell = fmt(wall, ".1f")
    if wall is not None and repeat > 1:
        time_cell += " (median of %d)" % len(r)
    if variant == "colmap_rig_ba" and wall is not None:
        time_cell += " BA only"
    cells += [time_cell, fmt(rss, ".0f")]
    if variant == "colmap_lidar_mapper" and wall and colmap_time:
        cells.append("%.2f" % (colmap_time / wall))
    else:
        cells.append("-")
    rows.append("| " + " | ".join(cells) + " |")
    if failed_runs:
        notes.append("%s: runs %s exited non-zero" % (variant, failed_runs))

print("Dataset `%s`, database `%s`." % (data, database))
print()
print("\n".join(rows))
print()
print("Accuracy of the first repetition (colmap_lidar_eval); registered images are distinct "
      "over all models (the rig BA row: of the one adjusted model); s maps model units to "
      "metres (similarity alignment); wall time in seconds%s." %
      (", median over %d repetitions, max RSS the largest" % repeat if repeat > 1 else ""))
for n in notes:
    print("- " + n)
print()
print("Runs (wall s, max RSS MiB, exit):")
for variant in ("colmap_mapper", "colmap_rig_ba", "colmap_lidar_mapper"):
    r = runs.get(variant, [])
    if r:
        print("- %s: %s" % (variant, "; ".join(
            "%.1f s, %s MiB, %d" % (w, "%.0f" % (m / 1024.0) if m is not None else "n/a", rc) for w, m, rc in r)))
EOF
echo "table: $WORK/table.md"
