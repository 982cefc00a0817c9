#!/usr/bin/env bash
# Configures and builds colmap-lidar (Release unless CMAKE_ARGS say otherwise)
# into build/ with both cores. CMAKE_ARGS apply when BUILD_DIR is configured
# for the first time (scripts/run_tests.sh --sanitize passes the sanitizer's).
# Usage: bash scripts/build.sh [BUILD_DIR [CMAKE_ARGS...]]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${1:-$root/build}
shift || true
generator=()
if command -v ninja >/dev/null 2>&1; then generator=(-G Ninja); fi
if [[ ! -f "$build_dir/CMakeCache.txt" ]]; then
  cmake -S "$root" -B "$build_dir" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
fi
cmake --build "$build_dir" --parallel "$(nproc)"
