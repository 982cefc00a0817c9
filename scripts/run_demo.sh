#!/usr/bin/env bash
# The main job on the built-in default: installs, builds, generates a small
# textured stereo scene (4 stations, 8 images), runs COLMAP's own feature
# extraction and matching on it, and reads the resulting database with
# colmap_lidar_mapper. (The full LiDAR pipeline will run here once it exists.)
# Usage: bash scripts/run_demo.sh [OUTPUT_DIR]   (default: ./colmap_lidar_demo)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-$PWD/colmap_lidar_demo}
bash "$root/scripts/install_deps.sh"
bash "$root/scripts/build.sh" "$root/build"
bin="$root/build/tools"

if [[ -e "$out/database.db" ]]; then
  echo "run_demo: $out/database.db exists; choose another OUTPUT_DIR or remove it" >&2
  exit 1
fi
mkdir -p "$out"
echo "[1/4] generating stereo images and their true poses in $out"
params=$("$bin/colmap_lidar_demo_images" --image_path "$out/images" \
  --ground_truth_path "$out/ground_truth" --num_stations 4 --seed 1)

echo "[2/4] colmap feature_extractor (PINHOLE $params)"
QT_QPA_PLATFORM=offscreen colmap feature_extractor \
  --database_path "$out/database.db" --image_path "$out/images" \
  --ImageReader.single_camera_per_folder 1 --ImageReader.camera_model PINHOLE \
  --ImageReader.camera_params "$params" --SiftExtraction.use_gpu 0 \
  > "$out/feature_extractor.log" 2>&1

echo "[3/4] colmap exhaustive_matcher"
QT_QPA_PLATFORM=offscreen colmap exhaustive_matcher \
  --database_path "$out/database.db" --SiftMatching.use_gpu 0 \
  > "$out/exhaustive_matcher.log" 2>&1

echo "[4/4] colmap_lidar_mapper database_info"
"$bin/colmap_lidar_mapper" database_info --database_path "$out/database.db" \
  | tee "$out/database_info.json"

echo
echo "The true poses, written by colmap-lidar as a COLMAP model, as COLMAP reads them:"
colmap model_analyzer --path "$out/ground_truth" 2>&1 | grep -E "Cameras|Images|Points" || true
echo
echo "Done: database $out/database.db, images $out/images, ground truth $out/ground_truth"
