#!/usr/bin/env bash
# The layering of the libraries, checked on their #include lines. Each folder
# is one library (one layer); a file may include the project headers of the
# layers listed for its folder and no others (docs/ARCHITECTURE.md draws the
# same table). The build runs this (target check_layers, part of `all`), so a
# forbidden include fails the build.
#
# Usage: bash scripts/check_layers.sh [SOURCE_ROOT]
#   SOURCE_ROOT defaults to the repository this script is in.
# Exit status 0 when every include is allowed, 1 otherwise (each offending
# line printed as FILE:LINE: ...), 2 for a usage error.
set -euo pipefail
root=${1:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}
if [[ ! -d "$root/base" || ! -d "$root/colmap_ext" ]]; then
  echo "usage: bash scripts/check_layers.sh [SOURCE_ROOT] (no base/ and colmap_ext/ in $root)" >&2
  exit 2
fi

# The layers, bottom up, and what each may include (itself included).
layers="base colmap_ext lidar stereo_rig sfm eval datasets report tools"
allowed_for() {
  case "$1" in
    base) echo "base" ;;
    colmap_ext) echo "base colmap_ext" ;;
    lidar) echo "base lidar" ;;
    stereo_rig) echo "base colmap_ext stereo_rig" ;;
    sfm) echo "base colmap_ext lidar stereo_rig sfm" ;;
    eval) echo "base colmap_ext lidar stereo_rig sfm eval" ;;
    datasets) echo "base colmap_ext lidar datasets" ;;
    report) echo "base colmap_ext lidar stereo_rig sfm eval report" ;;
    tools) echo "base colmap_ext lidar stereo_rig sfm eval datasets report tools" ;;
  esac
}

status=0
cd "$root"
include_pattern='^#include "([^"]+)"'
for own in $layers; do
  allowed=" $(allowed_for "$own") "
  while IFS= read -r file; do
    line=0
    while IFS= read -r text; do
      line=$((line + 1))
      [[ "$text" =~ $include_pattern ]] || continue
      header=${BASH_REMATCH[1]}
      [[ "$header" == */* ]] || continue  # same-folder or third-party quoted includes
      layer=${header%%/*}
      [[ " $layers tests " == *" $layer "* ]] || continue  # not a project header
      if [[ "$allowed" != *" $layer "* ]]; then
        echo "$file:$line: includes $header (layer $layer), which layer $own may not use" >&2
        status=1
      fi
    done < "$file"
  done < <(find "$own" -name '*.h' -o -name '*.cc' | sort)
done
# Every folder with sources is a layer of the table.
while IFS= read -r dir; do
  [[ " $layers tests build " == *" $dir "* ]] && continue
  echo "$dir/: sources in a folder that is no layer of scripts/check_layers.sh; add it to the table" >&2
  status=1
done < <(find . -mindepth 2 -name '*.cc' -not -path './build*' -not -path './.git/*' \
           | cut -d/ -f2 | sort -u)
if [[ $status -eq 0 ]]; then echo "layers: every #include allowed"; fi
exit $status
