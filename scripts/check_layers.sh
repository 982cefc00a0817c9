#!/usr/bin/env bash
# The layering of the libraries, checked on their #include lines: each
# library may include the project headers of the layers listed for it and
# no others (docs/ARCHITECTURE.md draws the same table). The build runs this
# (target check_layers, part of `all`), so a forbidden include fails the build.
#
# Usage: bash scripts/check_layers.sh [SOURCE_ROOT]
#   SOURCE_ROOT defaults to the repository this script is in.
# Exit status 0 when every include is allowed, 1 otherwise (each offending
# line printed as FILE:LINE: ...), 2 for a usage error.
set -euo pipefail
root=${1:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}
if [[ ! -d "$root/colmap_ext" ]]; then
  echo "usage: bash scripts/check_layers.sh [SOURCE_ROOT] (no colmap_ext/ in $root)" >&2
  exit 2
fi

# The libraries, as layer names, and the headers that belong to each.
lidar_core="cell_key occupancy_grid octomap_grid point_cloud scan_io scan_planes"
lidar_validation="pair_validation image_consistency"
lidar_refinement="joint_refinement"

# The layer a project header (DIR/NAME.h) belongs to, in $layer (no
# subshells: this runs for every include line of the tree on every build).
layer_of() {
  local dir=${1%%/*} name=${1##*/}
  name=${name%.h}
  case "$dir" in
    colmap_ext | stereo_rig | tools | tests) layer=$dir ;;
    lidar)
      if [[ " $lidar_core " == *" $name "* ]]; then layer=lidar_core
      elif [[ " $lidar_validation " == *" $name "* ]]; then layer=lidar_validation
      elif [[ " $lidar_refinement " == *" $name "* ]]; then layer=lidar_refinement
      else layer=lidar_unassigned
      fi ;;
    *) layer=other ;;
  esac
}

# What each layer may include (itself included).
allowed_for() {
  case "$1" in
    colmap_ext) echo "colmap_ext" ;;
    lidar_core) echo "lidar_core" ;;
    stereo_rig) echo "colmap_ext stereo_rig" ;;
    lidar_validation) echo "colmap_ext lidar_core stereo_rig lidar_validation" ;;
    lidar_refinement) echo "colmap_ext lidar_core stereo_rig lidar_refinement" ;;
    tools) echo "colmap_ext lidar_core stereo_rig lidar_validation lidar_refinement tools" ;;
    *) echo "" ;;
  esac
}

status=0
cd "$root"
include_pattern='^#include "([^"]+)"'
for file in colmap_ext/*.h colmap_ext/*.cc lidar/*.h lidar/*.cc stereo_rig/*.h stereo_rig/*.cc \
            tools/*.h tools/*.cc tools/synth/*.h tools/synth/*.cc; do
  [[ -f "$file" ]] || continue
  base=${file%.cc}
  layer_of "${base%.h}.h"
  own=$layer
  if [[ "$own" == lidar_unassigned ]]; then
    echo "$file: a lidar/ file in no layer of scripts/check_layers.sh; add it to one" >&2
    status=1
    continue
  fi
  allowed=" $(allowed_for "$own") "
  line=0
  while IFS= read -r text; do
    line=$((line + 1))
    [[ "$text" =~ $include_pattern ]] || continue
    header=${BASH_REMATCH[1]}
    [[ "$header" == */* ]] || continue  # same-folder or third-party quoted includes
    layer_of "$header"
    [[ "$layer" == other ]] && continue  # not a project header
    if [[ "$allowed" != *" $layer "* ]]; then
      echo "$file:$line: includes $header (layer $layer), which layer $own may not use" >&2
      status=1
    fi
  done < "$file"
done
if [[ $status -eq 0 ]]; then echo "layers: every #include allowed"; fi
exit $status
