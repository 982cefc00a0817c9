#!/usr/bin/env bash
# same_behaviour.sh BIN_DIR OUT_DIR NAME=DATASET[:DATABASE] ...
#
# A behaviour snapshot of a colmap-lidar build, to compare two builds of a
# change meant to keep behaviour (issue 12's redesign; docs/BENCHMARKS.md).
# BIN_DIR is a build's tools/ folder (colmap_lidar_mapper, colmap_lidar_eval).
# Each scene is a dataset folder (images/, lidar/, rig.json, ground_truth/)
# and its matched database (default DATASET/database.db). For each scene it
# writes under OUT_DIR/NAME/:
#   motions.csv        a. colmap_lidar_mapper relative_motions
#   validation.csv     b. colmap_lidar_mapper filter_pairs with the cycle check
#   sparse/            c. the full mapper (sparse/0, sparse/report.json), mapper.log
#   eval.json eval.txt colmap_lidar_eval of sparse/0 against the ground truth
#   summary.txt        rows, sha256s, extrinsic change, ATE, scale error, registered
# and OUT_DIR/timings.txt (every step's wall time and peak RSS).
# NUM_THREADS=N passes --num_threads N to every step; with N=1 the mapper is
# bit-reproducible run to run (with several threads Ceres' sums differ in the
# last digits), so compare two builds with NUM_THREADS=1:
#   NUM_THREADS=1 bash scripts/same_behaviour.sh OLD/build/tools /tmp/old corridor=DATA
#   NUM_THREADS=1 bash scripts/same_behaviour.sh build/tools /tmp/new corridor=DATA
#   diff <(grep -v '^time' /tmp/old/corridor/summary.txt) <(grep -v '^time' /tmp/new/corridor/summary.txt)
#
# The databases are only read: each is copied with its -wal/-shm into a
# staging folder, every working copy is made from there with sqlite3 .backup,
# and the source's sha256 is checked before and after.
set -euo pipefail

die() { echo "same_behaviour.sh: error: $*" >&2; exit 1; }
log() { echo "[$(date +%H:%M:%S)] $*" >&2; }

[[ $# -ge 3 ]] || die "usage: $0 BIN_DIR OUT_DIR NAME=DATASET[:DATABASE] ..."
BIN_DIR=$(realpath -e "$1") || die "BIN_DIR $1 does not exist"
mkdir -p "$2"
OUT_DIR=$(realpath -e "$2")
shift 2
SCENES=("$@")
THREAD_ARGS=()
if [[ -n ${NUM_THREADS:-} ]]; then
  [[ $NUM_THREADS =~ ^[0-9]+$ ]] || die "NUM_THREADS must be a number, not '$NUM_THREADS'"
  THREAD_ARGS=(--num_threads "$NUM_THREADS")
fi
HERE=$(dirname "$(realpath -e "${BASH_SOURCE[0]}")")

MAPPER="$BIN_DIR/colmap_lidar_mapper"
EVAL="$BIN_DIR/colmap_lidar_eval"
for exe in "$MAPPER" "$EVAL"; do
  [[ -x $exe ]] || die "$exe is missing or not executable (BIN_DIR must be a build's tools/ folder)"
done
for tool in sqlite3 sha256sum python3 /usr/bin/time; do
  command -v "$tool" >/dev/null || die "$tool not found"
done
[[ -f $HERE/summarize_behaviour.py ]] || die "$HERE/summarize_behaviour.py missing (it sits beside same_behaviour.sh)"

# The flag that turns the cycle check on in filter_pairs, from this build's help.
FILTER_HELP=$("$MAPPER" filter_pairs --help 2>&1) || die "colmap_lidar_mapper filter_pairs --help failed"
if grep -q -- '--Validation.cycle_check' <<<"$FILTER_HELP"; then
  CYCLE_FLAG=(--Validation.cycle_check 1)
elif grep -q -- '--cycle_check' <<<"$FILTER_HELP"; then
  CYCLE_FLAG=(--cycle_check)   # builds before the flags took the --Section.option names
else
  die "filter_pairs --help names no cycle-check flag; check the flags by hand"
fi

scene_paths() {  # scene_paths NAME=DATASET[:DATABASE]: sets SCENE DATASET SRC_DB
  [[ $1 == *=* ]] || die "scene '$1': expected NAME=DATASET[:DATABASE]"
  SCENE=${1%%=*}
  local rest=${1#*=}
  DATASET=${rest%%:*}
  if [[ $rest == *:* ]]; then SRC_DB=${rest#*:}; else SRC_DB=$DATASET/database.db; fi
  [[ -n $SCENE && $SCENE != */* ]] || die "scene '$1': the name must be a plain word"
  for p in "$DATASET/images" "$DATASET/lidar" "$DATASET/rig.json" "$DATASET/ground_truth" "$SRC_DB"; do
    [[ -e $p ]] || die "scene $SCENE: $p is missing"
  done
}

src_hashes() {  # sha256 of the source database and its -wal/-shm (those present)
  local f
  for f in "$1" "$1-wal" "$1-shm"; do [[ -e $f ]] && sha256sum "$f"; done
  return 0
}

# run_step NAME DIR CMD...: runs CMD in DIR, stdout -> NAME.out, stderr -> NAME.err
# (unless the command redirects itself), wall time + peak RSS -> NAME.time and timings.txt
run_step() {
  local name=$1 dir=$2; shift 2
  log "$SCENE: $name: $*"
  local rc=0
  ( cd "$dir" && /usr/bin/time -f "%e %M" -o "$dir/$name.time" "$@" >"$dir/$name.out" 2>"$dir/$name.err" ) || rc=$?
  local wall rss
  read -r wall rss < <(tail -1 "$dir/$name.time") || true
  printf '%-9s %-17s %8s s wall %8s KB peak RSS  exit %d\n' "$SCENE" "$name" "${wall:-?}" "${rss:-?}" "$rc" \
    | tee -a "$OUT_DIR/timings.txt" >&2
  if [[ $rc -ne 0 ]]; then
    echo "---- last lines of $dir/$name.err:" >&2; tail -20 "$dir/$name.err" >&2 || true
    die "$SCENE: step $name failed (exit $rc); see $dir/$name.err"
  fi
}

fresh_copy() {  # fresh_copy STAGED DST: single-file copy with the WAL's content
  local staged=$1 dst=$2
  rm -f "$dst" "$dst-wal" "$dst-shm" "$dst-journal"
  sqlite3 "$staged" ".backup '$dst'" || die "sqlite3 .backup of $staged to $dst failed"
  local n
  n=$(sqlite3 "$dst" "SELECT COUNT(*) FROM two_view_geometries;") || die "$dst: cannot read two_view_geometries"
  [[ $n -gt 0 ]] || die "$dst: two_view_geometries is empty (the WAL's content was lost?)"
  echo "$n"
}

{
  echo "# same_behaviour.sh $(date -Is)  BIN_DIR=$BIN_DIR  NUM_THREADS=${NUM_THREADS:-default}  host load: $(uptime)"
} >>"$OUT_DIR/timings.txt"

for SCENE_ARG in "${SCENES[@]}"; do
  scene_paths "$SCENE_ARG"
  S="$OUT_DIR/$SCENE"
  [[ -e $S ]] && { log "$SCENE: removing the previous $S"; rm -rf "$S"; }
  mkdir -p "$S/.staging"
  src_hashes "$SRC_DB" >"$S/source_db.sha256.before"

  # Stage: the database and its -wal/-shm copied together (the source is never opened).
  for suffix in "" -wal -shm; do
    [[ -e $SRC_DB$suffix ]] && cp -p "$SRC_DB$suffix" "$S/.staging/src.db$suffix"
  done
  src_hashes "$SRC_DB" >"$S/.staging/check_after_copy"
  if ! cmp -s "$S/source_db.sha256.before" "$S/.staging/check_after_copy"; then
    die "$SCENE: $SRC_DB changed while it was being copied; is something writing to it?"
  fi
  integrity=$(sqlite3 "$S/.staging/src.db" "PRAGMA integrity_check;" | head -1)
  [[ $integrity == ok ]] || die "$SCENE: staged copy of $SRC_DB fails integrity_check: $integrity"

  n_tvg=$(fresh_copy "$S/.staging/src.db" "$S/db.db")
  log "$SCENE: db.db has $n_tvg two_view_geometries rows"
  {
    echo "source_database $SRC_DB"
    echo "two_view_geometries_rows $n_tvg"
    echo "two_view_geometries_config_counts $(sqlite3 "$S/db.db" "SELECT group_concat(config || ':' || n, ' ') FROM (SELECT config, COUNT(*) n FROM two_view_geometries GROUP BY config ORDER BY config);")"
    echo "images $(sqlite3 "$S/db.db" "SELECT COUNT(*) FROM images;")"
    echo "matches_rows $(sqlite3 "$S/db.db" "SELECT COUNT(*) FROM matches;")"
  } >"$S/db_info.txt"

  RIG=$DATASET/rig.json LIDAR=$DATASET/lidar IMAGES=$DATASET/images GT=$DATASET/ground_truth

  # Manifest of the inputs (so a later run can tell whether the dataset itself changed).
  ( cd "$DATASET" && find images lidar ground_truth rig.json -type f -print0 | LC_ALL=C sort -z \
      | xargs -0 sha256sum ) >"$S/inputs.sha256"
  cat "$S/source_db.sha256.before" >>"$S/inputs.sha256"
  echo "inputs_digest $(sed 's#  /.*/#  #' "$S/inputs.sha256" | sha256sum | cut -d' ' -f1) ($(wc -l <"$S/inputs.sha256") files)" >>"$S/db_info.txt"

  # a. relative motions
  run_step relative_motions "$S" "$MAPPER" relative_motions --database_path "$S/db.db" \
    --rig_config "$RIG" --output_path "$S/motions.csv" "${THREAD_ARGS[@]}"
  [[ -s $S/motions.csv ]] || die "$SCENE: motions.csv was not written"

  # b. filter pairs (grid, image and cycle checks); marks pairs DEGENERATE in db.db
  run_step filter_pairs "$S" "$MAPPER" filter_pairs --database_path "$S/db.db" --rig_config "$RIG" \
    --lidar_path "$LIDAR" --motions_path "$S/motions.csv" --output_path "$S/validation.csv" "${CYCLE_FLAG[@]}" "${THREAD_ARGS[@]}"
  [[ -s $S/validation.csv ]] || die "$SCENE: validation.csv was not written"

  # c. the full mapper on another fresh copy, then the evaluation of model 0
  n_tvg2=$(fresh_copy "$S/.staging/src.db" "$S/db2.db")
  [[ $n_tvg2 == "$n_tvg" ]] || die "$SCENE: db2.db has $n_tvg2 two_view_geometries rows, db.db had $n_tvg"
  run_step mapper "$S" "$MAPPER" --database_path "$S/db2.db" --image_path "$IMAGES" \
    --lidar_path "$LIDAR" --rig_config "$RIG" --output_path "$S/sparse" "${THREAD_ARGS[@]}"
  cp "$S/mapper.err" "$S/mapper.log"
  [[ -d $S/sparse/0 ]] || die "$SCENE: the mapper wrote no model $S/sparse/0"
  [[ -f $S/sparse/report.json ]] || die "$SCENE: the mapper wrote no $S/sparse/report.json"
  cp "$S/sparse/report.json" "$S/report.json"

  run_step eval "$S" "$EVAL" --model_path "$S/sparse/0" --ground_truth_path "$GT" \
    --output_path "$S/eval.json"
  cp "$S/eval.out" "$S/eval.txt"
  [[ -f $S/eval.json ]] || die "$SCENE: colmap_lidar_eval wrote no eval.json"

  # The source must be untouched.
  src_hashes "$SRC_DB" >"$S/source_db.sha256.after"
  cmp -s "$S/source_db.sha256.before" "$S/source_db.sha256.after" \
    || die "$SCENE: $SRC_DB (or its -wal/-shm) changed during the run!"
  rm -rf "$S/.staging"

  python3 "$HERE/summarize_behaviour.py" "$S" "$SCENE" "filter_pairs cycle flag: ${CYCLE_FLAG[*]:-(none; on by default)}; NUM_THREADS=${NUM_THREADS:-default}" \
    >"$S/summary.txt" || die "$SCENE: summarize_behaviour.py failed"
  log "$SCENE: done"
  cat "$S/summary.txt" >&2
done
echo "# done $(date -Is)  host load: $(uptime)" >>"$OUT_DIR/timings.txt"
log "all scenes done; results in $OUT_DIR"
