#!/usr/bin/env bash
# Installs every dependency of colmap-lidar from Debian 12 (bookworm) packages.
# Idempotent: when every package is already present it only checks and exits.
# Usage: bash scripts/install_deps.sh
set -euo pipefail

PACKAGES=(
  # toolchain
  g++ cmake ninja-build pkg-config
  # COLMAP, the program (3.8 on bookworm): we talk to it through its database,
  # its model files and its command line.
  colmap sqlite3
  # libraries
  libeigen3-dev libceres-dev libsqlite3-dev liboctomap-dev libpcl-dev
  libflann-dev liblz4-dev libopengv-dev nlohmann-json3-dev libcli11-dev libstb-dev
  # tests
  libgtest-dev libgmock-dev
  # fuzzing (scripts/fuzz.sh): clang with libFuzzer and the sanitizer runtimes
  clang libclang-rt-14-dev
  # benchmarks (peak memory; bench_mapper.sh reads the database with python3)
  time python3
  # GUI check of output models (colmap gui under a virtual X server)
  xvfb imagemagick
)

missing=()
for pkg in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
  if [[ "$status" != "install ok installed" ]]; then
    missing+=("$pkg")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null 2>&1; then
    SUDO="sudo"
  else
    echo "install_deps: missing packages (${missing[*]}) and not root; run as root" >&2
    exit 1
  fi
fi

echo "install_deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install_deps: done"
