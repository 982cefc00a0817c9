#!/usr/bin/env bash
# The paper's Table I on a generated scene with repeated signs, and COLMAP's
# own mapper on the unfiltered and on the filtered database.
#
#   bash scripts/bench_validation.sh [WORK_DIR]
#
# Steps: colmap_lidar_synth -> extract_and_match (COLMAP) -> relative_motions
# -> colmap_lidar_eval_validation (Table I against the ground truth) ->
# filter_pairs (grid + cycle check) on copies of the database, once more with
# --reject_unvalidated -> colmap mapper on the three databases ->
# colmap_lidar_eval on each output.
# Settings from the environment (defaults in brackets): TRAJECTORY [loop],
# NUM_STATIONS [36], SEED [5], SIGN_DESIGNS [3], SIGN_INSTANCES [3],
# SIGN_HEIGHT_SPREAD [1.0] (metres; identical signs at different heights),
# STANDOFF [4] (metres from the facade), WIDTH
# [800], HEIGHT [600], FEATURES [2500], LIDAR_PERTURBATION_DEG [0.5],
# LIDAR_PERTURBATION_M [0.02] (error of rig.json's lidar_from_rig, the
# extrinsic the grid check uses), SKIP_MAPPER [0] (1: Table I only),
# BUILD_DIR [build]. An existing WORK_DIR/dataset with a database is reused.
set -euo pipefail

cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
TOOLS="$BUILD_DIR/tools"
WORK=${1:-/tmp/colmap_lidar_bench_validation}
TRAJECTORY=${TRAJECTORY:-loop}
NUM_STATIONS=${NUM_STATIONS:-36}
SEED=${SEED:-5}
SIGN_DESIGNS=${SIGN_DESIGNS:-3}
SIGN_INSTANCES=${SIGN_INSTANCES:-3}
SIGN_HEIGHT_SPREAD=${SIGN_HEIGHT_SPREAD:-1.0}
STANDOFF=${STANDOFF:-4}
WIDTH=${WIDTH:-800}
HEIGHT=${HEIGHT:-600}
FEATURES=${FEATURES:-2500}
LIDAR_PERTURBATION_DEG=${LIDAR_PERTURBATION_DEG:-0.5}
LIDAR_PERTURBATION_M=${LIDAR_PERTURBATION_M:-0.02}
SKIP_MAPPER=${SKIP_MAPPER:-0}

for tool in colmap_lidar_synth colmap_lidar_mapper colmap_lidar_eval_validation colmap_lidar_eval; do
  if [ ! -x "$TOOLS/$tool" ]; then
    echo "bench_validation: $TOOLS/$tool is missing; run scripts/build.sh first" >&2
    exit 1
  fi
done
DATA="$WORK/dataset"
mkdir -p "$WORK"
step() { echo "== $* ($(date +%H:%M:%S))"; }

if [ ! -f "$DATA/database.db" ]; then
  step "generate: $TRAJECTORY, $NUM_STATIONS stations, seed $SEED, ${WIDTH}x$HEIGHT"
  "$TOOLS/colmap_lidar_synth" --output_path "$DATA" --overwrite --trajectory "$TRAJECTORY" \
    --num_stations "$NUM_STATIONS" --seed "$SEED" --standoff "$STANDOFF" --num_sign_designs "$SIGN_DESIGNS" \
    --sign_instances "$SIGN_INSTANCES" --sign_height_spread "$SIGN_HEIGHT_SPREAD" --width "$WIDTH" --height "$HEIGHT" \
    --lidar_perturbation_deg "$LIDAR_PERTURBATION_DEG" --lidar_perturbation_m "$LIDAR_PERTURBATION_M"
  step "COLMAP extraction and matching, $FEATURES features"
  "$TOOLS/colmap_lidar_mapper" extract_and_match --dataset_path "$DATA" \
    --max_num_features "$FEATURES" > "$WORK/extract_and_match.json"
  cp "$DATA/database.db" "$WORK/database_unfiltered.db"
else
  step "reusing $DATA"
  [ -f "$WORK/database_unfiltered.db" ] || cp "$DATA/database.db" "$WORK/database_unfiltered.db"
fi

step "relative motions"
"$TOOLS/colmap_lidar_mapper" relative_motions --database_path "$WORK/database_unfiltered.db" \
  --rig_config "$DATA/rig.json" --output_path "$WORK/motions.csv"

step "Table I (rig.json's extrinsic, off by $LIDAR_PERTURBATION_DEG deg / $LIDAR_PERTURBATION_M m)"
"$TOOLS/colmap_lidar_eval_validation" --motions_path "$WORK/motions.csv" \
  --rig_config "$DATA/rig.json" --lidar_path "$DATA/lidar" \
  --ground_truth_path "$DATA/ground_truth" --database_path "$WORK/database_unfiltered.db" \
  --output_path "$WORK/table1.json" | tee "$WORK/table1.md"

step "Table I with the true extrinsic (ground_truth/rig.json)"
"$TOOLS/colmap_lidar_eval_validation" --motions_path "$WORK/motions.csv" \
  --rig_config "$DATA/ground_truth/rig.json" --lidar_path "$DATA/lidar" \
  --ground_truth_path "$DATA/ground_truth" --database_path "$WORK/database_unfiltered.db" \
  --output_path "$WORK/table1_true_extrinsic.json" \
  | tee "$WORK/table1_true_extrinsic.md"

if [ "$SKIP_MAPPER" = 1 ]; then exit 0; fi

step "filter_pairs (grid + cycle check) on a copy of the database"
cp "$WORK/database_unfiltered.db" "$WORK/database_filtered.db"
"$TOOLS/colmap_lidar_mapper" filter_pairs --database_path "$WORK/database_filtered.db" \
  --rig_config "$DATA/rig.json" --lidar_path "$DATA/lidar" --motions_path "$WORK/motions.csv" \
  --output_path "$WORK/validation.csv" --Validation.cycle_check 1 | tee "$WORK/filter_pairs.txt"

step "filter_pairs --reject_unvalidated (only validated station pairs reach COLMAP)"
cp "$WORK/database_unfiltered.db" "$WORK/database_validated_only.db"
"$TOOLS/colmap_lidar_mapper" filter_pairs --database_path "$WORK/database_validated_only.db" \
  --rig_config "$DATA/rig.json" --lidar_path "$DATA/lidar" --motions_path "$WORK/motions.csv" \
  --output_path "$WORK/validation_validated_only.csv" --Validation.cycle_check 1 --reject_unvalidated \
  | tee "$WORK/filter_pairs_validated_only.txt"

for variant in unfiltered filtered validated_only; do
  step "colmap mapper on the $variant database"
  rm -rf "$WORK/sparse_$variant"
  mkdir -p "$WORK/sparse_$variant"
  start=$(date +%s)
  QT_QPA_PLATFORM=offscreen colmap mapper --database_path "$WORK/database_$variant.db" \
    --image_path "$DATA/images" --output_path "$WORK/sparse_$variant" \
    > "$WORK/mapper_$variant.log" 2>&1
  echo "colmap mapper ($variant): $(( $(date +%s) - start )) s"
  "$TOOLS/colmap_lidar_eval" --model_path "$WORK/sparse_$variant" \
    --ground_truth_path "$DATA/ground_truth" --output_path "$WORK/eval_$variant.json" \
    | tee "$WORK/eval_$variant.txt"
done
