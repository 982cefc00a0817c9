#!/usr/bin/env bash
# Installs the dependencies, builds, and runs every test; then fuzzes each
# fuzz target briefly (10 s, from its seed corpus; scripts/fuzz.sh).
# This is the README's test command; .ci/run calls exactly this.
# Usage: bash scripts/run_tests.sh [--sanitize] [--no-fuzz]
#   --sanitize  build everything with AddressSanitizer + UndefinedBehavior-
#               Sanitizer into build-sanitize/ and run the whole suite there;
#               any report fails the test that made it (no brief fuzzing)
#   --no-fuzz   skip the brief fuzzing
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
sanitize=0
fuzz=1
for arg in "$@"; do
  case "$arg" in
    --sanitize) sanitize=1; fuzz=0 ;;
    --no-fuzz) fuzz=0 ;;
    *) echo "usage: bash scripts/run_tests.sh [--sanitize] [--no-fuzz]" >&2; exit 2 ;;
  esac
done
bash "$root/scripts/install_deps.sh"
if [[ $sanitize -eq 1 ]]; then
  build=$root/build-sanitize
  bash "$root/scripts/build.sh" "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCOLMAP_LIDAR_SANITIZE=ON
  # Any report ends the process with an error; leaks are reported at exit.
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  export LSAN_OPTIONS=suppressions=$root/tests/lsan_suppressions.txt:print_suppressions=0
else
  build=$root/build
  bash "$root/scripts/build.sh" "$build"
fi
cd "$build"
ctest --output-on-failure --parallel "$(nproc)"
if [[ $fuzz -eq 1 ]]; then
  if command -v clang++ >/dev/null 2>&1; then
    bash "$root/scripts/fuzz.sh" "${FUZZ_SECONDS:-10}"
  else
    echo "run_tests: clang++ absent, brief fuzzing skipped (scripts/install_deps.sh installs it)"
  fi
fi
