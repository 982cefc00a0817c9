#!/usr/bin/env bash
# Benchmark of the scan occupancy grid and the consistency-ratio check
# (colmap_lidar_bench_grid): build time of each scan's grid and the time of
# one station pair checked both ways (r_c of A in B and of B in A), with the
# identity and the true motion, and the plain OctoMap build for comparison.
# Runs on the first two scans of a synthetic dataset (a 2-station corridor
# generated into a temporary folder unless one is given) and on KITTI scans
# 000000 and 000001 where the sample is in shared/ (skipped otherwise).
# Times are medians (and minima) over REPETITIONS runs; use a Release build.
# The grids reach MAX_RANGE metres (default 30, more cells than the grid's own
# default range of 11.5 m at 0.1 m cells, so the slower case; 0 = that default).
# Usage: [BUILD_DIR=DIR] [MAX_RANGE=M] bash scripts/bench_grid.sh [SYNTH_DATASET] [REPETITIONS]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${BUILD_DIR:-$root/build}
dataset=${1:-}
repetitions=${2:-20}
max_range=${MAX_RANGE:-30}
kitti=$root/../shared/data/kitti_odom_seq02

bench=$build/tools/colmap_lidar_bench_grid
synth=$build/tools/colmap_lidar_synth
for program in "$bench" "$synth"; do
  if [[ ! -x $program ]]; then
    echo "bench_grid: no $program; build first (bash scripts/build.sh)" >&2
    exit 1
  fi
done
build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$build/CMakeCache.txt")
if [[ $build_type != Release ]]; then
  echo "bench_grid: $build is a '$build_type' build; time a Release one" >&2
  exit 1
fi

# Rigid motions as 3x4 row-major matrices [R | t] in awk; `params` prints one
# as qw qx qy qz tx ty tz, the form of --b_from_a.
se3_awk='
function from_params(p, M,   n, w, x, y, z) {
  n = sqrt(p[1] * p[1] + p[2] * p[2] + p[3] * p[3] + p[4] * p[4])
  w = p[1] / n; x = p[2] / n; y = p[3] / n; z = p[4] / n
  M[1] = 1 - 2 * (y * y + z * z); M[2] = 2 * (x * y - w * z); M[3] = 2 * (x * z + w * y)
  M[5] = 2 * (x * y + w * z); M[6] = 1 - 2 * (x * x + z * z); M[7] = 2 * (y * z - w * x)
  M[9] = 2 * (x * z - w * y); M[10] = 2 * (y * z + w * x); M[11] = 1 - 2 * (x * x + y * y)
  M[4] = p[5]; M[8] = p[6]; M[12] = p[7]
}
function mul(A, B, C,   i, j, k, s) {
  for (i = 0; i < 3; i++) for (j = 0; j < 4; j++) {
    s = (j == 3) ? A[4 * i + 4] : 0
    for (k = 0; k < 3; k++) s += A[4 * i + k + 1] * B[4 * k + j + 1]
    C[4 * i + j + 1] = s
  }
}
function inv(A, B,   i, j) {
  for (i = 0; i < 3; i++) for (j = 0; j < 3; j++) B[4 * i + j + 1] = A[4 * j + i + 1]
  for (i = 0; i < 3; i++) {
    B[4 * i + 4] = -(B[4 * i + 1] * A[4] + B[4 * i + 2] * A[8] + B[4 * i + 3] * A[12])
  }
}
function params(M,   t, s, w, x, y, z) {
  t = M[1] + M[6] + M[11]
  if (t > 0) {
    s = 2 * sqrt(t + 1); w = s / 4
    x = (M[10] - M[7]) / s; y = (M[3] - M[9]) / s; z = (M[5] - M[2]) / s
  } else if (M[1] > M[6] && M[1] > M[11]) {
    s = 2 * sqrt(1 + M[1] - M[6] - M[11]); x = s / 4
    w = (M[10] - M[7]) / s; y = (M[2] + M[5]) / s; z = (M[3] + M[9]) / s
  } else if (M[6] > M[11]) {
    s = 2 * sqrt(1 + M[6] - M[1] - M[11]); y = s / 4
    w = (M[3] - M[9]) / s; x = (M[2] + M[5]) / s; z = (M[7] + M[10]) / s
  } else {
    s = 2 * sqrt(1 + M[11] - M[1] - M[6]); z = s / 4
    w = (M[5] - M[2]) / s; x = (M[3] + M[9]) / s; y = (M[7] + M[10]) / s
  }
  printf "%.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", w, x, y, z, M[4], M[8], M[12]
}'

# Synthetic: lidar_b_from_lidar_a = L * left_b_from_world * left_a_from_world^-1 * L^-1
# with L = lidar_from_rig (ground_truth/rig.json; the rig frame is the left
# camera's) and the left cameras' poses of ground_truth/images.txt.
synthetic_motion() {
  local gt=$1 a=$2 b=$3 json lidar
  json=$(tr -d ' \n' < "$gt/rig.json")
  lidar="$(sed -n 's/.*"lidar_from_rig_rotation":\[\([^]]*\)\].*/\1/p' <<< "$json"),"
  lidar+=$(sed -n 's/.*"lidar_from_rig_translation":\[\([^]]*\)\].*/\1/p' <<< "$json")
  lidar=${lidar//,/ }
  awk -v lidar="$lidar" -v a="left/$a.png" -v b="left/$b.png" "$se3_awk"'
    $NF == a { for (k = 1; k <= 7; k++) pa[k] = $(k + 1) }
    $NF == b { for (k = 1; k <= 7; k++) pb[k] = $(k + 1) }
    END {
      split(lidar, pl, " ")
      from_params(pl, L); inv(L, Li); from_params(pa, A); inv(A, Ai); from_params(pb, B)
      mul(B, Ai, BA); mul(L, BA, T); mul(T, Li, M); params(M)
    }' "$gt/images.txt"
}

# KITTI: velo_b_from_velo_a = Tr^-1 * P_b^-1 * P_a * Tr with P_i = world_from_cam0
# (poses_gt_02.txt, line i + 1) and Tr = cam0_from_velo (calib.txt).
kitti_motion() {
  local a=$1 b=$2
  awk -v a=$((10#$a + 1)) -v b=$((10#$b + 1)) "$se3_awk"'
    FILENAME ~ /calib/ && $1 == "Tr:" { for (k = 1; k <= 12; k++) Tr[k] = $(k + 1) }
    FILENAME ~ /poses/ && FNR == a { for (k = 1; k <= 12; k++) Pa[k] = $k }
    FILENAME ~ /poses/ && FNR == b { for (k = 1; k <= 12; k++) Pb[k] = $k }
    END { inv(Tr, Tri); inv(Pb, Pbi); mul(Pbi, Pa, BA); mul(Tri, BA, T); mul(T, Tr, M); params(M) }
  ' "$kitti/calib.txt" "$kitti/poses_gt_02.txt"
}

echo "colmap_lidar_bench_grid ($build), $(nproc) cores," \
  "load average $(cut -d' ' -f1-3 /proc/loadavg)"
if [[ -z $dataset ]]; then
  work=$(mktemp -d /tmp/colmap_lidar_bench_grid.XXXXXX)
  trap 'rm -rf "$work"' EXIT
  dataset=$work/corridor
  synth_args=(--output_path "$dataset" --num_stations 2 --trajectory corridor --seed 3)
  echo "generating: colmap_lidar_synth ${synth_args[*]}"
  "$synth" "${synth_args[@]}" > "$work/synth.log"
fi
mapfile -t scans < <(find "$dataset/lidar" -maxdepth 1 -type f | sort | head -n 2)
if [[ ${#scans[@]} -lt 2 ]]; then
  echo "bench_grid: $dataset/lidar has fewer than two scans" >&2
  exit 1
fi
a=$(basename "${scans[0]%.*}")
b=$(basename "${scans[1]%.*}")
echo
with_motion=()
if [[ -f $dataset/ground_truth/images.txt && -f $dataset/ground_truth/rig.json ]]; then
  read -r -a motion < <(synthetic_motion "$dataset/ground_truth" "$a" "$b")
  with_motion=(--b_from_a "${motion[@]}")
  echo "== synthetic scans $a, $b of $dataset (true motion from ground_truth/)"
else
  echo "== synthetic scans $a, $b of $dataset (no ground truth: identity only)"
fi
"$bench" --scan_a "${scans[0]}" --scan_b "${scans[1]}" --repetitions "$repetitions" --octomap \
  --max_range "$max_range" "${with_motion[@]}"

echo
if [[ -d $kitti/lidar ]]; then
  read -r -a motion < <(kitti_motion 000000 000001)
  echo "== KITTI odometry 02 scans 000000, 000001 (true motion from poses_gt_02.txt)"
  "$bench" --scan_a "$kitti/lidar/000000.bin" --scan_b "$kitti/lidar/000001.bin" \
    --repetitions "$repetitions" --max_range "$max_range" --octomap --b_from_a "${motion[@]}"
else
  echo "== KITTI skipped: no sample at $kitti/lidar"
fi
