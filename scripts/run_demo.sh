#!/usr/bin/env bash
# The main job on the built-in default: installs, builds, generates a small
# synthetic scene (a 12-station corridor with repeated signs: 24 images, 12
# LiDAR scans, ground truth), runs COLMAP's own feature extraction and
# matching on it, and reports what the matching found against the ground
# truth, then solves the metric relative motion of every station pair and
# scores it against the truth. (The LiDAR stages join this command as they
# land.)
# Usage: bash scripts/run_demo.sh [OUTPUT_DIR]   (default: ./colmap_lidar_demo)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-$PWD/colmap_lidar_demo}
bash "$root/scripts/install_deps.sh"
bash "$root/scripts/build.sh" "$root/build"
bin="$root/build/tools"
dataset="$out/dataset"

if [[ -e "$dataset" ]]; then
  echo "run_demo: $dataset exists; choose another OUTPUT_DIR or remove it" >&2
  exit 1
fi
mkdir -p "$out"

echo "[1/6] colmap_lidar_synth: 12-station corridor into $dataset"
"$bin/colmap_lidar_synth" --output_path "$dataset" --num_stations 12 --trajectory corridor \
  --seed 1 --width 640 --height 480

echo "[2/6] colmap feature_extractor + exhaustive_matcher (colmap_lidar_mapper extract_and_match)"
"$bin/colmap_lidar_mapper" extract_and_match --dataset_path "$dataset" --max_num_features 2000 \
  > "$out/database_info.json"
cat "$out/database_info.json"

echo "[3/6] what the matching found, against the ground truth"
"$bin/colmap_lidar_match_report" --database_path "$dataset/database.db" \
  --ground_truth_path "$dataset/ground_truth" --output_path "$out/match_report.json"

echo "[4/6] relative motions between stations (3-view / 4-view, metric)"
"$bin/colmap_lidar_mapper" relative_motions --database_path "$dataset/database.db" \
  --rig_config "$dataset/rig.json" --output_path "$out/motions.csv" 2> "$out/relative_motions.log"

echo "[5/6] the motions against the ground truth (wrong ones come from the repeated signs;"
echo "      the LiDAR validation stage is there to reject them)"
"$bin/colmap_lidar_eval_motions" --motions_path "$out/motions.csv" \
  --ground_truth_path "$dataset/ground_truth" > "$out/motions_eval.txt"
tail -3 "$out/motions_eval.txt"

echo "[6/6] the ground truth, written by colmap-lidar as a COLMAP model, as COLMAP reads it:"
colmap model_analyzer --path "$dataset/ground_truth" 2>&1 | grep -E "Cameras|Images" || true
echo
echo "Done: dataset $dataset, database $dataset/database.db, reports in $out"
