#!/usr/bin/env bash
# Pair selection against exhaustive matching (issue 13): on each scene, which
# of the station pairs whose exhaustively matched motion is correct the
# selection keeps, how many pairs it selects, and the mapper's model from the
# selected pairs against the model from exhaustive matching.
#
#   bash scripts/bench_pair_selection.sh [WORK_DIR]
#
# Per scene (WORK_DIR/NAME):
#   data          colmap_lidar_synth (or the KITTI converter), then
#                 extract_and_match --pair_selection none (features only)
#   exhaustive    colmap exhaustive_matcher on a copy
#   motions       colmap_lidar_mapper relative_motions on it, scored by
#                 colmap_lidar_eval_motions against the ground truth: the
#                 station pairs whose motion is correct (0.5 deg, 5 cm)
#   select        colmap_lidar_mapper select_pairs, then colmap
#                 matches_importer --match_type pairs on another copy
#   map           colmap_lidar_mapper on each matched database, each model
#                 scored by colmap_lidar_eval
# WORK_DIR/table.md: per scene the recall (correct exhaustive motions whose
# station pair is selected), the share of station pairs selected, the pairs
# missed, and both models' rigid ATE and scale error.
#
# Settings from the environment (defaults in brackets): SCENES [the list
# below: NAME=TRAJECTORY,STATIONS,SEED, or NAME=kitti], WIDTH [640], HEIGHT
# [480], FEATURES [2000], SYNTH_OPTIONS ["--lidar_perturbation_deg 0.5
# --lidar_perturbation_m 0.02"], SELECT_OPTIONS [] (extra select_pairs
# flags), KITTI_DIR [../shared/data/kitti_odom_seq02; the kitti scene is
# skipped, saying so, where it is absent], COLMAP [colmap], BUILD_DIR
# [build], REUSE [1] (keep a scene's data and exhaustive database when they
# exist; 0 regenerates).
set -euo pipefail

die() { echo "bench_pair_selection: $*" >&2; exit 1; }
[ $# -le 1 ] || { echo "usage: bash scripts/bench_pair_selection.sh [WORK_DIR]" >&2; exit 2; }
WORK=$(realpath -m -- "${1:-/tmp/colmap_lidar_bench_pair_selection}")
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD_DIR=${BUILD_DIR:-build}
TOOLS=$(realpath -m -- "$BUILD_DIR/tools")
SCENES=${SCENES:-"loop36=loop,36,7 corridor24=corridor,24,3 sparse20=sparse,20,5 facade24=facade,24,11 kitti02=kitti"}
WIDTH=${WIDTH:-640}
HEIGHT=${HEIGHT:-480}
FEATURES=${FEATURES:-2000}
SYNTH_OPTIONS=${SYNTH_OPTIONS:---lidar_perturbation_deg 0.5 --lidar_perturbation_m 0.02}
SELECT_OPTIONS=${SELECT_OPTIONS:-}
KITTI_DIR=${KITTI_DIR:-$ROOT/../shared/data/kitti_odom_seq02}
COLMAP=${COLMAP:-colmap}
REUSE=${REUSE:-1}
export QT_QPA_PLATFORM=offscreen

command -v "$COLMAP" > /dev/null || die "'$COLMAP' (COLMAP 3.8) is not installed; run scripts/install_deps.sh"
for tool in colmap_lidar_synth colmap_lidar_mapper colmap_lidar_eval colmap_lidar_eval_motions \
  colmap_lidar_convert_kitti; do
  [ -x "$TOOLS/$tool" ] || die "$TOOLS/$tool is missing; run scripts/build.sh first"
done
command -v python3 > /dev/null || die "python3 is missing (reads the lists and the evaluations)"
mkdir -p "$WORK"

copy_database() {
  rm -f "$2" "$2-wal" "$2-shm"
  cp "$1" "$2"
  if [ -s "$1-wal" ]; then cp "$1-wal" "$2-wal"; fi
}
step() { echo "== $SCENE: $* ($(date +%H:%M:%S))"; }

run_scene() {
  local spec=$1 dir=$WORK/$SCENE data
  data=$dir/data
  mkdir -p "$dir"
  if [ "$REUSE" != 1 ] || [ ! -f "$dir/extracted.db" ]; then
    rm -rf "$data" "$dir/extracted.db" "$dir/exhaustive.db"
    if [ "$spec" = kitti ]; then
      step "KITTI converter ($KITTI_DIR)"
      "$TOOLS/colmap_lidar_convert_kitti" --kitti_path "$KITTI_DIR" --output_path "$data" \
        > "$dir/convert.log" 2>&1 || die "the KITTI converter failed; see $dir/convert.log"
      # KITTI's images are 1241 x 376: the extraction keeps COLMAP's default size.
    else
      local trajectory stations seed
      IFS=, read -r trajectory stations seed <<< "$spec"
      step "generate: $trajectory, $stations stations, seed $seed"
      # shellcheck disable=SC2086
      "$TOOLS/colmap_lidar_synth" --output_path "$data" --trajectory "$trajectory" \
        --num_stations "$stations" --seed "$seed" --width "$WIDTH" --height "$HEIGHT" \
        $SYNTH_OPTIONS > "$dir/generate.log" 2>&1 || die "the generator failed; see $dir/generate.log"
    fi
    step "extract ($FEATURES features an image)"
    "$TOOLS/colmap_lidar_mapper" extract_and_match --dataset_path "$data" \
      --database_path "$dir/extracted.db" --pair_selection none --max_num_features "$FEATURES" \
      > "$dir/extract.log" 2>&1 || die "extraction failed; see $dir/extract.log"
  fi
  if [ "$REUSE" != 1 ] || [ ! -f "$dir/exhaustive.db" ]; then
    step "colmap exhaustive_matcher"
    copy_database "$dir/extracted.db" "$dir/exhaustive.tmp.db"
    "$COLMAP" exhaustive_matcher --database_path "$dir/exhaustive.tmp.db" --SiftMatching.use_gpu 0 \
      > "$dir/exhaustive.log" 2>&1 || die "exhaustive matching failed; see $dir/exhaustive.log"
    for suffix in "" -wal -shm; do
      [ -e "$dir/exhaustive.tmp.db$suffix" ] && mv "$dir/exhaustive.tmp.db$suffix" "$dir/exhaustive.db$suffix"
    done
  fi
  step "relative motions of the exhaustive database, scored"
  "$TOOLS/colmap_lidar_mapper" relative_motions --database_path "$dir/exhaustive.db" \
    --rig_config "$data/rig.json" --output_path "$dir/motions.csv" > "$dir/motions.log" 2>&1 \
    || die "relative_motions failed; see $dir/motions.log"
  "$TOOLS/colmap_lidar_eval_motions" --motions_path "$dir/motions.csv" \
    --ground_truth_path "$data/ground_truth" > "$dir/motions_eval.txt" 2>&1 \
    || die "colmap_lidar_eval_motions failed; see $dir/motions_eval.txt"

  step "select_pairs, colmap matches_importer"
  copy_database "$dir/extracted.db" "$dir/selected.db"
  rm -f "$dir/pairs.txt"
  local t0 t1
  t0=$(date +%s.%N)
  # shellcheck disable=SC2086
  "$TOOLS/colmap_lidar_mapper" select_pairs --database_path "$dir/selected.db" \
    --lidar_path "$data/lidar" --rig_config "$data/rig.json" --output_path "$dir/pairs.txt" \
    $SELECT_OPTIONS > "$dir/select.log" 2>&1 || die "select_pairs failed; see $dir/select.log"
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f\n", b - a }' > "$dir/select.seconds"
  "$COLMAP" matches_importer --database_path "$dir/selected.db" --match_list_path "$dir/pairs.txt" \
    --match_type pairs --SiftMatching.use_gpu 0 > "$dir/match.log" 2>&1 \
    || die "colmap matches_importer failed; see $dir/match.log"

  local variant
  for variant in exhaustive selected; do
    step "colmap_lidar_mapper on the $variant database"
    copy_database "$dir/$variant.db" "$dir/map_$variant.db"
    rm -rf "$dir/map_$variant"
    "$TOOLS/colmap_lidar_mapper" --database_path "$dir/map_$variant.db" --image_path "$data/images" \
      --lidar_path "$data/lidar" --rig_config "$data/rig.json" --output_path "$dir/map_$variant" \
      > "$dir/map_$variant.log" 2>&1 || echo "   colmap_lidar_mapper failed; see $dir/map_$variant.log" >&2
    rm -f "$dir/map_$variant.eval.json"
    if [ -d "$dir/map_$variant/0" ]; then
      "$TOOLS/colmap_lidar_eval" --model_path "$dir/map_$variant" --ground_truth_path "$data/ground_truth" \
        --output_path "$dir/map_$variant.eval.json" > "$dir/map_$variant.eval.txt" 2>&1 \
        || echo "   colmap_lidar_eval failed; see $dir/map_$variant.eval.txt" >&2
    fi
    rm -f "$dir/map_$variant.db" "$dir/map_$variant.db-wal" "$dir/map_$variant.db-shm"
  done
}

DONE=""
for entry in $SCENES; do
  SCENE=${entry%%=*}
  spec=${entry#*=}
  if [ "$spec" = kitti ] && [ ! -f "$KITTI_DIR/poses_gt_02.txt" ] && [ ! -f "$WORK/$SCENE/extracted.db" ]; then
    echo "== $SCENE: skipped, the KITTI sample is absent ($KITTI_DIR)"
    continue
  fi
  run_scene "$spec"
  DONE="$DONE $SCENE"
done

python3 - "$WORK" $DONE << 'EOF' | tee "$WORK/table.md"
import json, os, sys
work, scenes = sys.argv[1], sys.argv[2:]
station = lambda name: os.path.splitext(os.path.basename(name))[0]
print("| scene | stations | station pairs selected | correct exhaustive motions | of them selected | "
      "select_pairs | rigid ATE exhaustive / selected | scale error exhaustive / selected |")
print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
missed_lines = []
for scene in scenes:
    d = os.path.join(work, scene)
    lines = [l.split() for l in open(os.path.join(d, "pairs.txt")) if l.strip()]
    names = {station(n) for l in lines for n in l}
    selected = {tuple(sorted((station(a), station(b)))) for a, b in lines if station(a) != station(b)}
    correct = set()
    for l in open(os.path.join(d, "motions_eval.txt")):
        f = l.split()
        if len(f) >= 7 and f[0] != "station_i" and f[-1] != "WRONG":
            try:
                float(f[4]); float(f[5])
            except ValueError:
                continue
            correct.add(tuple(sorted((f[0], f[1]))))
    n = len(names)
    total = n * (n - 1) // 2
    hit = correct & selected
    missed = sorted(correct - selected)
    def score(variant):
        p = os.path.join(d, f"map_{variant}.eval.json")
        if not os.path.exists(p):
            return None
        e = json.load(open(p))
        m = e["models"][0] if e["models"] else None
        if not m or not m.get("alignment_determined"):
            return None
        return (m["rigid"]["ate_rmse_m"], m["similarity"]["scale_error"], e["num_distinct_registered"],
                e["num_ground_truth_images"], e["num_models"])
    ex, se = score("exhaustive"), score("selected")
    fmt_ate = lambda s: "-" if s is None else f"{1000 * s[0]:.2f} mm ({s[2]}/{s[3]} images, {s[4]} model(s))"
    fmt_scale = lambda s: "-" if s is None else f"{100 * abs(s[1]):.3f}%"
    seconds = open(os.path.join(d, "select.seconds")).read().strip()
    recall = 100 * len(hit) / len(correct) if correct else 100.0
    print(f"| {scene} | {n} | {len(selected)} of {total} ({100 * len(selected) / total:.1f}%) | {len(correct)} | "
          f"{len(hit)} ({recall:.1f}%) | {seconds} s | {fmt_ate(ex)} / {fmt_ate(se)} | "
          f"{fmt_scale(ex)} / {fmt_scale(se)} |")
    if missed:
        missed_lines.append(f"- {scene}: missed " + ", ".join(f"{a}-{b}" for a, b in missed))
print()
print("\n".join(missed_lines) if missed_lines else "- no correct exhaustive motion missed")
EOF
