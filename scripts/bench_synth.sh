#!/usr/bin/env bash
# Benchmark of the dataset generator: wall time and peak memory of
# colmap_lidar_synth for a large dataset (default: 300 stations, 600 images
# of 1024x768, 300 scans), repeated RUNS times; prints each run and the
# median. Release build, all cores.
# Usage: bash scripts/bench_synth.sh [NUM_STATIONS] [RUNS] [WORK_DIR]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
stations=${1:-300}
runs=${2:-3}
work=${3:-$(mktemp -d /tmp/colmap_lidar_bench_synth.XXXXXX)}
bash "$root/scripts/build.sh" "$root/build" > /dev/null
synth="$root/build/tools/colmap_lidar_synth"
mkdir -p "$work"
echo "colmap_lidar_synth --num_stations $stations --trajectory loop --width 1024 --height 768 ($(nproc) cores)"
times=()
for run in $(seq 1 "$runs"); do
  rm -rf "$work/dataset"
  /usr/bin/time -f "%e %M" -o "$work/time.txt" \
    "$synth" --output_path "$work/dataset" --num_stations "$stations" --trajectory loop \
    --width 1024 --height 768 --seed "$run" > "$work/synth.log"
  read -r seconds kbytes < "$work/time.txt"
  images=$(find "$work/dataset/images" -name '*.png' | wc -l)
  scans=$(find "$work/dataset/lidar" -name '*.pcd' | wc -l)
  size=$(du -sh "$work/dataset" | cut -f1)
  echo "run $run: ${seconds} s, peak RSS $((kbytes / 1024)) MiB, $images images, $scans scans, $size"
  times+=("$seconds")
done
median=$(printf '%s\n' "${times[@]}" | sort -n | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}')
echo "median wall time: $median s over $runs runs"
rm -rf "$work/dataset"
