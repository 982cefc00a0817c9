#!/usr/bin/env bash
# The layering check accepts the tree as it is and fails, naming the file
# and line, when a library includes a header of a layer it may not use: the
# LiDAR core including stereo_rig's stations, colmap_ext including the LiDAR
# core, and stereo_rig including a pipeline stage of sfm (a layer above it).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
check=$root/scripts/check_layers.sh
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bash "$check" "$root" > /dev/null || { echo "FAIL: the tree itself does not pass"; exit 1; }
for case in "lidar/occupancy_grid.h|stereo_rig/stations.h" "colmap_ext/database.cc|lidar/point_cloud.h" \
            "stereo_rig/stations.cc|sfm/cycle_check.h"; do
  file=${case%%|*}
  header=${case#*|}
  rm -rf "$work/tree" && mkdir -p "$work/tree"
  for dir in base colmap_ext lidar stereo_rig sfm eval datasets tools; do
    cp -r "$root/$dir" "$work/tree/"
  done
  printf '#include "%s"\n' "$header" >> "$work/tree/$file"
  if bash "$check" "$work/tree" 2> "$work/err" > /dev/null; then
    echo "FAIL: $file including $header passed the check"
    exit 1
  fi
  grep -q "^$file:[0-9]*: includes $header" "$work/err" ||
    { echo "FAIL: the message does not name $file and $header:"; cat "$work/err"; exit 1; }
done
echo "PASS: the tree passes; forbidden includes fail with their file and line"
