#!/usr/bin/env bash
# The main job on the built-in default: installs, builds, generates a small
# synthetic scene (a 12-station corridor with repeated signs at different
# heights: 24 images, 12 LiDAR scans, ground truth), runs `colmap_lidar_mapper automatic` on it
# (COLMAP's own feature extraction and matching, then relative motions, LiDAR
# validation, global poses, RANSAC triangulation, the joint bundle adjustment
# with the extrinsic refined from rig.json's 5 cm / 2 degree error), says
# where the model is, scores it against the ground
# truth and lets COLMAP's model_analyzer count it. (Signs at one height on a
# straight corridor are the case the LiDAR cannot tell apart: see
# docs/VALIDATION.md.)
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

echo "[1/4] colmap_lidar_synth: 12-station corridor into $dataset"
"$bin/colmap_lidar_synth" --output_path "$dataset" --num_stations 12 --trajectory corridor \
  --seed 1 --width 640 --height 480 --sign_height_spread 1.0

echo "[2/4] colmap_lidar_mapper automatic (COLMAP extraction + matching, then the pipeline)"
"$bin/colmap_lidar_mapper" automatic --dataset_path "$dataset" --output_path "$out/sparse" \
  --max_num_features 2000 --ground_truth_path "$dataset/ground_truth" 2> "$out/mapper.log"

echo "[3/4] the model against the ground truth"
"$bin/colmap_lidar_eval" --model_path "$out/sparse/0" --ground_truth_path "$dataset/ground_truth" \
  --output_path "$out/eval.json" | grep -E "registered|similarity|scale error|wrong registrations"

echo "[4/4] the model as COLMAP's model_analyzer reads it:"
QT_QPA_PLATFORM=offscreen colmap model_analyzer --path "$out/sparse/0" 2>&1 \
  | grep -E "Cameras|Images|Points|Mean reprojection" || true
echo
echo "Done: model $out/sparse/0 (COLMAP binary model, lidar_cloud.ply, rig.json),"
echo "      report $out/sparse/report.html (open it in a browser; the numbers in report.json),"
echo "      evaluation $out/eval.json, log $out/mapper.log"
