#!/usr/bin/env bash
# Converts the KITTI odometry sample into the project's dataset layout
# (images/left|right, lidar/, rig.json, ground_truth/), building the converter
# first if it is missing.
# Usage: bash scripts/convert_kitti.sh OUTPUT_DIR [KITTI_DIR]
#   KITTI_DIR defaults to <repo>/../shared/data/kitti_odom_seq02.
# Further converter options (e.g. --overwrite, --max_stations N) may follow.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [[ $# -lt 1 ]]; then
  echo "usage: bash scripts/convert_kitti.sh OUTPUT_DIR [KITTI_DIR] [converter options]" >&2
  exit 2
fi
output_dir=$1
shift
kitti_dir=$root/../shared/data/kitti_odom_seq02
if [[ $# -ge 1 && $1 != -* ]]; then
  kitti_dir=$1
  shift
fi
converter=$root/build/tools/colmap_lidar_convert_kitti
if [[ ! -x "$converter" ]]; then
  bash "$root/scripts/build.sh"
  if [[ ! -x "$converter" ]]; then
    echo "error: the build did not produce $converter" >&2
    exit 1
  fi
fi
"$converter" --kitti_path "$kitti_dir" --output_path "$output_dir" "$@"
