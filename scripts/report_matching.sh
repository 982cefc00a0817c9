#!/usr/bin/env bash
# COLMAP's feature extraction and matching on a generated scene, reported
# against the ground truth: features per image, inliers per neighbouring
# station pair, and the verified pairs between stations that do not overlap.
# Usage: bash scripts/report_matching.sh [NUM_STATIONS] [TRAJECTORY] [MAX_FEATURES] [WORK_DIR]
#        (defaults: 20 corridor 4000 a new folder under /tmp)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
stations=${1:-20}
trajectory=${2:-corridor}
features=${3:-4000}
work=${4:-$(mktemp -d /tmp/colmap_lidar_matching.XXXXXX)}
bash "$root/scripts/build.sh" "$root/build" > /dev/null
bin="$root/build/tools"
dataset="$work/dataset"
"$bin/colmap_lidar_synth" --output_path "$dataset" --num_stations "$stations" \
  --trajectory "$trajectory" --seed 1
start=$(date +%s)
"$bin/colmap_lidar_mapper" extract_and_match --dataset_path "$dataset" \
  --max_num_features "$features" > "$work/database_info.json"
echo "COLMAP extraction + exhaustive matching: $(( $(date +%s) - start )) s"
"$bin/colmap_lidar_match_report" --database_path "$dataset/database.db" \
  --ground_truth_path "$dataset/ground_truth" --output_path "$work/match_report.json"
echo "report: $work/match_report.json"
