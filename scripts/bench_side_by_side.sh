#!/usr/bin/env bash
# colmap_lidar_mapper against colmap mapper on the same matched database, side
# by side (issue 13): RUNS times, ours then COLMAP's, each on a fresh copy of
# DATABASE, wall time and peak memory from /usr/bin/time; then the medians and
# their ratios.
#
#   bash scripts/bench_side_by_side.sh DATASET DATABASE [RUNS] [WORK_DIR]
#
# DATASET holds images/, lidar/ and rig.json (colmap_lidar_synth's layout,
# docs/DATASET_FORMAT.md); DATABASE is a COLMAP database with matches (for
# example bench_scale.sh's WORK_DIR/matched.db). RUNS defaults to 3,
# WORK_DIR to /tmp/colmap_lidar_side_by_side. COLMAP's mapper runs with the
# intrinsics fixed (--Mapper.ba_refine_* 0), as ours holds them. Settings
# from the environment: BUILD_DIR [build], COLMAP [colmap]. Nothing in
# DATASET or DATABASE is changed. Needs sqlite3, python3 and /usr/bin/time.
set -euo pipefail

die() { echo "bench_side_by_side: $*" >&2; exit 1; }
if [ $# -lt 2 ] || [ $# -gt 4 ]; then
  echo "usage: bash scripts/bench_side_by_side.sh DATASET DATABASE [RUNS] [WORK_DIR]" >&2
  exit 2
fi
DATASET=$(realpath -- "$1") || die "no dataset folder '$1'"
DATABASE=$(realpath -- "$2") || die "no database '$2'"
RUNS=${3:-3}
WORK=$(realpath -m -- "${4:-/tmp/colmap_lidar_side_by_side}")
case "$RUNS" in '' | *[!0-9]* | 0) die "RUNS must be a positive number, not '$RUNS'" ;; esac
cd "$(dirname "$0")/.."
TOOLS=$(realpath -m -- "${BUILD_DIR:-build}/tools")
COLMAP=${COLMAP:-colmap}
export QT_QPA_PLATFORM=offscreen
[ -x "$TOOLS/colmap_lidar_mapper" ] || die "$TOOLS/colmap_lidar_mapper is missing; run scripts/build.sh first"
command -v "$COLMAP" > /dev/null || die "'$COLMAP' (COLMAP 3.8) is not installed; run scripts/install_deps.sh"
for tool in sqlite3 python3; do command -v $tool > /dev/null || die "$tool is missing"; done
[ -x /usr/bin/time ] || die "/usr/bin/time is missing (package time)"
for f in images lidar rig.json; do [ -e "$DATASET/$f" ] || die "$DATASET/$f is missing"; done
[ -f "$DATABASE" ] || die "$DATABASE is not a file"
mkdir -p "$WORK"
RESULTS="$WORK/runs.tsv"
printf 'run\tmapper\tseconds\tpeak_kb\n' > "$RESULTS"

for run in $(seq 1 "$RUNS"); do
  rm -rf "$WORK/ours" "$WORK/ours.db"* "$WORK/colmap" "$WORK/colmap.db"*
  sqlite3 "$DATABASE" ".backup '$WORK/ours.db'"
  sqlite3 "$DATABASE" ".backup '$WORK/colmap.db'"
  mkdir -p "$WORK/colmap"
  /usr/bin/time -f "%e %M" -o "$WORK/ours.time" "$TOOLS/colmap_lidar_mapper" \
    --database_path "$WORK/ours.db" --image_path "$DATASET/images" \
    --lidar_path "$DATASET/lidar" --rig_config "$DATASET/rig.json" \
    --output_path "$WORK/ours" > "$WORK/ours_$run.log" 2>&1 ||
    die "colmap_lidar_mapper failed in run $run (log $WORK/ours_$run.log)"
  /usr/bin/time -f "%e %M" -o "$WORK/colmap.time" "$COLMAP" mapper \
    --database_path "$WORK/colmap.db" --image_path "$DATASET/images" \
    --output_path "$WORK/colmap" --Mapper.ba_refine_focal_length 0 \
    --Mapper.ba_refine_principal_point 0 --Mapper.ba_refine_extra_params 0 \
    > "$WORK/colmap_$run.log" 2>&1 || die "colmap mapper failed in run $run (log $WORK/colmap_$run.log)"
  read -r ours_s ours_kb < "$WORK/ours.time"
  read -r colmap_s colmap_kb < "$WORK/colmap.time"
  printf '%s\tcolmap_lidar_mapper\t%s\t%s\n%s\tcolmap_mapper\t%s\t%s\n' \
    "$run" "$ours_s" "$ours_kb" "$run" "$colmap_s" "$colmap_kb" >> "$RESULTS"
  echo "run $run: colmap_lidar_mapper $ours_s s, $ours_kb KB; colmap mapper $colmap_s s, $colmap_kb KB"
done

python3 - "$RESULTS" << 'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1]), delimiter='\t'))
def of(mapper, key):
    return [float(r[key]) for r in rows if r['mapper'] == mapper]
ours_s, colmap_s = of('colmap_lidar_mapper', 'seconds'), of('colmap_mapper', 'seconds')
ours_kb, colmap_kb = of('colmap_lidar_mapper', 'peak_kb'), of('colmap_mapper', 'peak_kb')
per_run = ', '.join(f'{a / b:.2f}' for a, b in zip(ours_s, colmap_s))
print(f'per-run wall-time ratios: {per_run}')
print(f'medians: colmap_lidar_mapper {statistics.median(ours_s):.1f} s, '
      f'{statistics.median(ours_kb) / 1000:.0f} MB; colmap mapper {statistics.median(colmap_s):.1f} s, '
      f'{statistics.median(colmap_kb) / 1000:.0f} MB')
print(f'ratio of the medians: wall time {statistics.median(ours_s) / statistics.median(colmap_s):.2f}, '
      f'peak memory {statistics.median(ours_kb) / statistics.median(colmap_kb):.2f}')
PY
echo "table: $RESULTS"
