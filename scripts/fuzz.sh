#!/usr/bin/env bash
# Builds the fuzz targets (tests/fuzz) with clang, libFuzzer, ASan and UBSan
# into build-fuzz/ and fuzzes each for SECONDS, two at a time (the cores),
# starting from its seed corpus (tests/fuzz/corpus/NAME, never written) and
# the corpus earlier runs grew (build-fuzz/corpus/NAME). Prints one line per
# target (executions, coverage, corpus size) and exits non-zero if any
# target found a crash, a hang (an input over 10 s), a leak or an
# out-of-memory (over 2 GB); the input is kept as build-fuzz/findings/NAME-*
# and replays with `build-fuzz/tests/fuzz/NAME_fuzzer FILE`.
# Usage: bash scripts/fuzz.sh SECONDS [TARGET...]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [[ $# -lt 1 || ! "$1" =~ ^[0-9]+$ ]]; then
  echo "usage: bash scripts/fuzz.sh SECONDS [TARGET...]" >&2
  exit 2
fi
seconds=$1
shift
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then
  targets=(scan_pcd scan_ply scan_kitti rig_config csv database_blob sparse_model)
fi
build=${FUZZ_BUILD_DIR:-$root/build-fuzz}
if ! command -v clang++ >/dev/null 2>&1; then
  echo "fuzz: clang++ not found (scripts/install_deps.sh installs clang and libclang-rt-14-dev)" >&2
  exit 1
fi
generator=()
if command -v ninja >/dev/null 2>&1; then generator=(-G Ninja); fi
if [[ ! -f "$build/CMakeCache.txt" ]]; then
  mkdir -p "$build"
  cmake -S "$root" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_COMPILER=clang++ -DCOLMAP_LIDAR_FUZZ=ON > "$build/configure.log" 2>&1 ||
    { cat "$build/configure.log" >&2; exit 1; }
fi
cmake --build "$build" --target fuzz_targets --parallel "$(nproc)" > "$build/fuzz_build.log" 2>&1 ||
  { tail -40 "$build/fuzz_build.log" >&2; exit 1; }

mkdir -p "$build/findings" "$build/logs"
run_one() {
  local name=$1
  local corpus=$build/corpus/$name
  mkdir -p "$corpus"
  # -timeout: an input taking over 10 s is a hang; -rss_limit_mb: over 2 GB
  # (and any single malloc over it) is an out-of-memory; leaks are reported
  # by LeakSanitizer at the end of each input.
  set +e
  "$build/tests/fuzz/${name}_fuzzer" -max_total_time="$seconds" -timeout=10 \
    -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
    -artifact_prefix="$build/findings/$name-" "$corpus" "$root/tests/fuzz/corpus/$name" \
    > "$build/logs/$name.log" 2>&1
  echo $? > "$build/logs/$name.rc"
  set -e
}

jobs=$(nproc)
running=0
for name in "${targets[@]}"; do
  if [[ ! -d "$root/tests/fuzz/corpus/$name" ]]; then
    echo "fuzz: no target '$name' (tests/fuzz/corpus/$name missing)" >&2
    exit 2
  fi
  run_one "$name" &
  running=$((running + 1))
  if [[ $running -ge $jobs ]]; then
    wait -n
    running=$((running - 1))
  fi
done
wait

failed=0
printf '%-14s %12s %10s %8s %8s %8s  %s\n' target seconds executions exec/s cov corpus result
for name in "${targets[@]}"; do
  log=$build/logs/$name.log
  rc=$(cat "$build/logs/$name.rc")
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<< "$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<< "$last")
  result=ok
  if [[ $rc -ne 0 ]]; then
    result="FINDING (exit $rc): $(grep -m1 -E 'ERROR|SUMMARY|deadly|timeout|out-of-memory|fuzz:' "$log" || echo see log)"
    failed=1
  fi
  printf '%-14s %12s %10s %8s %8s %8s  %s\n' "$name" "$seconds" "${execs:-?}" "${rate:-?}" \
    "${cov:-?}" "${corp:-?}" "$result"
done
if [[ $failed -ne 0 ]]; then
  echo "fuzz: findings kept in $build/findings; logs in $build/logs" >&2
  exit 1
fi
echo "fuzz: ${#targets[@]} targets, $seconds s each, no finding"
