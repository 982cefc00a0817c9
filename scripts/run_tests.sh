#!/usr/bin/env bash
# Installs the dependencies, builds, and runs every test.
# This is the README's test command; .ci/run calls exactly this.
# Usage: bash scripts/run_tests.sh
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/install_deps.sh"
bash "$root/scripts/build.sh" "$root/build"
cd "$root/build"
ctest --output-on-failure --parallel "$(nproc)"
