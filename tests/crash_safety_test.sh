#!/usr/bin/env bash
# Crash safety (issue 14): the mapper, filter_pairs and apply_rig killed
# (SIGKILL) at random points leave the database untouched or fully updated,
# and never a partial model.
#
# A small scene is made once (colmap_lidar_synth, COLMAP's extraction and
# matching through extract_and_match, relative_motions). Each command is then
# run once to completion, which gives its duration and its "fully updated"
# reference; after that, on a fresh copy of the pristine database (and a
# fresh output folder) each time, it is started in the background and killed
# with kill -9 after a random time within its duration: half of the kills
# uniformly over the whole run, half over its late part, where the writes are
# (the mapper's output stage, what follows filter_pairs' last progress line,
# the second half of apply_rig). Kills that come after the command finished
# count as completed runs and are checked the same way; runs go on until KILLS
# kills have hit a live process (at most 4 * KILLS attempts). After each kill:
#   - the database, opened with sqlite3 (which recovers a -wal or rolls back a
#     hot -journal), passes PRAGMA integrity_check and its whole content
#     (.dump, sorted, and user_version) equals the pristine database or the
#     reference;
#   - filter_pairs: a validation table exists only next to a marked database,
#     and equals the reference table; its validation.html only beside it,
#     whole (ending in </html>);
#   - mapper: the output folder holds no model or complete ones: every
#     numbered folder has the reference's files, colmap_lidar_mapper
#     model_info reads it with the reference's cameras, images and keypoints,
#     colmap model_analyzer exits 0, its lidar_cloud.ply is as long as its
#     header says and its rig.json is whole; report.json only with every
#     model, report.html only with report.json and whole; nothing but the
#     mapper's temporaries (.N.writing..., report.json.tmp, report.html.tmp)
#     beside them;
#   - the command run again on what the kill left either works (the database
#     reaches the reference, the mapper writes a complete model) or refuses
#     with an "error:" message (printed), and never crashes.
#
# Usage: bash tests/crash_safety_test.sh TOOLS_DIR [KILLS]   (KILLS default 20)
#   SEED=N              seed of $RANDOM (default 14), printed with every
#                       failure; the same seed draws the same kill times (as
#                       fractions of the windows, which follow the measured
#                       durations)
#   COLMAP_EXE=PATH     the colmap program (default: colmap on the PATH)
#   CRASH_SAFETY_KEEP=1 keep the temporary folder (its path is printed)
# Exit status: 0 all checks passed, 1 a check failed, 77 skipped (no colmap or
# sqlite3 program).
set -euo pipefail
export LC_ALL=C
export QT_QPA_PLATFORM=offscreen

usage="usage: bash tests/crash_safety_test.sh TOOLS_DIR [KILLS]"
[[ $# -ge 1 && -n $1 ]] || { echo "$usage" >&2; exit 2; }
tools=$1
kills=${2:-20}
seed=${SEED:-14}
[[ $kills =~ ^[1-9][0-9]*$ ]] || { echo "$usage (KILLS a positive number)" >&2; exit 2; }
[[ $seed =~ ^[0-9]+$ ]] || { echo "crash_safety: SEED must be a number" >&2; exit 2; }
mapper=$tools/colmap_lidar_mapper
synth=$tools/colmap_lidar_synth
for exe in "$mapper" "$synth"; do
  [[ -x $exe ]] || { echo "crash_safety: $exe is not an executable (TOOLS_DIR: the build's tools folder)" >&2; exit 1; }
done
colmap=${COLMAP_EXE:-$(command -v colmap || true)}
if [[ -z $colmap || ! -x $colmap ]]; then
  echo "crash_safety: SKIP: the colmap program is not installed"
  exit 77
fi
if ! command -v sqlite3 > /dev/null; then
  echo "crash_safety: SKIP: the sqlite3 program is not installed"
  exit 77
fi

work=$(mktemp -d "${TMPDIR:-/tmp}/crash_safety.XXXXXX")
bg_pid=""
# SIGKILL to PID only while it is still a child of this shell (bash may have
# reaped it already, and its number could then belong to another process).
kill_child() {
  local stat
  read -r -a stat 2> /dev/null < "/proc/$1/stat" || return 0
  if [[ ${stat[3]} == "$$" ]]; then kill -9 "$1" 2> /dev/null || true; fi
}
cleanup() {
  if [[ -n $bg_pid ]]; then
    kill_child "$bg_pid"
    wait "$bg_pid" 2> /dev/null || true
  fi
  if [[ ${CRASH_SAFETY_KEEP:-0} == 1 ]]; then
    echo "crash_safety: kept $work"
  else
    rm -rf "$work"
  fi
}
trap cleanup EXIT

# Sleeping without a process per sleep: read with a timeout on a FIFO that
# this shell holds open for writing too (so no EOF, and no data).
mkfifo "$work/.fifo"
exec {sleep_fd}<> "$work/.fifo"
sleep_us() {
  (($1 > 0)) || return 0
  local s
  printf -v s '%d.%06d' $(($1 / 1000000)) $(($1 % 1000000))
  read -r -t "$s" -u "$sleep_fd" _ || true
}
now_us() { _now=${EPOCHREALTIME//[.,]/}; }
secs() { printf '%d.%03d' $(($1 / 1000000)) $((($1 % 1000000) / 1000)); }

RANDOM=$seed
now_us
test_start=$_now
echo "crash_safety: SEED=$seed KILLS=$kills tools $tools, colmap $colmap, work folder $work"

failures=0
fail() {
  echo "crash_safety: FAIL: $*"
  failures=$((failures + 1))
}
die() {
  echo "crash_safety: FAIL (setup): $*"
  exit 1
}

# --- the scene --------------------------------------------------------------
scene=$work/scene
dataset=$scene/dataset
mkdir -p "$scene"
"$synth" --output_path "$dataset" --num_stations 4 --trajectory corridor --seed 1 \
  --width 320 --height 240 --num_threads 2 > "$scene/synth.log" 2>&1 ||
  { cat "$scene/synth.log"; die "colmap_lidar_synth failed"; }
"$mapper" extract_and_match --dataset_path "$dataset" --database_path "$scene/matched.db" \
  --num_threads 2 --max_num_features 1000 --colmap_path "$colmap" > "$scene/match.log" 2>&1 ||
  { tail -20 "$scene/match.log"; die "extract_and_match failed"; }
"$mapper" relative_motions --database_path "$scene/matched.db" --rig_config "$dataset/rig.json" \
  --output_path "$scene/motions.csv" --num_threads 2 > "$scene/motions.log" 2>&1 ||
  { tail -20 "$scene/motions.log"; die "relative_motions failed"; }
# One solved station pair taken out of the table, so that filter_pairs
# --reject_unvalidated has image pairs to mark whatever COLMAP's threaded
# matching gave (once every pair was solved and validated, and the full run
# marked nothing).
(($(wc -l < "$scene/motions.csv") >= 3)) || die "relative_motions solved fewer than 2 pairs"
sed -i '$d' "$scene/motions.csv"
# The pristine files: one SQLite file each (COLMAP's are in WAL mode), the
# WAL checkpointed into it. apply_rig's needs database cameras that differ
# from the rig's: PINHOLE [fx, fy, cx, cy] becomes SIMPLE_PINHOLE [fy, cx,
# cy], as if COLMAP had guessed the intrinsics.
sqlite3 "$scene/matched.db" "PRAGMA wal_checkpoint(TRUNCATE);" > /dev/null
cp "$scene/matched.db" "$scene/guessed.db"
sqlite3 "$scene/guessed.db" "UPDATE cameras SET model = 0, params = substr(params, 9);" ||
  die "cannot change the cameras of $scene/guessed.db"
for db in matched guessed; do
  sqlite3 "$scene/$db.db" "PRAGMA wal_checkpoint(TRUNCATE);" > /dev/null
  mkdir -p "$scene/pristine_$db"
  cp "$scene/$db.db" "$scene/pristine_$db/database.db"
done
[[ -z $(find "$scene"/pristine_* -name '*-wal' -o -name '*-journal' -o -name '*-shm') ]] ||
  die "the pristine databases have -wal/-journal files"
echo "crash_safety: scene: 4 stations, $(sqlite3 "$scene/matched.db" 'SELECT COUNT(*) FROM images')" \
  "images, $(sqlite3 "$scene/matched.db" 'SELECT COUNT(*) FROM two_view_geometries') verified image pairs"

# The database's logical content: every table's schema and rows (.dump,
# sorted: row order does not matter) and user_version, hashed. sqlite3 opens
# it read-write, so a -wal is recovered and a hot -journal rolled back first.
db_hash() {
  local integrity
  integrity=$(sqlite3 "$1" "PRAGMA integrity_check;" 2>&1) || { echo "open failed: $integrity"; return 1; }
  [[ $integrity == ok ]] || { echo "integrity_check: $integrity"; return 1; }
  { sqlite3 "$1" "PRAGMA user_version;" && sqlite3 "$1" .dump; } | sort | sha256sum | cut -c1-64
}

# model_info's JSON, one key per line: the number of KEY.
info_key() { sed -n "s/^ *\"$2\": *\([0-9][0-9]*\),\{0,1\}$/\1/p" "$1"; }

json_ok() {
  if command -v python3 > /dev/null; then
    python3 -c 'import json, sys; json.load(open(sys.argv[1]))' "$1" 2> /dev/null
  else
    [[ -s $1 ]] && [[ $(tr -d ' \n\t\r' < "$1" | tail -c 1) =~ []}] ]]
  fi
}

# A binary PLY of float properties is as long as its header says.
# A report.html that was written whole: it ends with its closing tag.
html_ok() {
  [[ $(tail -c 8 "$1") == "</html>" ]]
}

ply_ok() {
  local file=$1 offset header n props size
  offset=$(grep -abo -m1 'end_header' "$file" | head -1 | cut -d: -f1) || return 1
  [[ -n $offset ]] || return 1
  header=$((offset + 11))
  n=$(head -c "$header" "$file" | sed -n 's/^element vertex \([0-9]*\)$/\1/p')
  props=$(head -c "$header" "$file" | grep -ac '^property ' || true)
  size=$(stat -c %s "$file")
  local floats uchars
  floats=$(head -c "$header" "$file" | grep -ac '^property float ' || true)
  uchars=$(head -c "$header" "$file" | grep -ac '^property uchar ' || true)
  if [[ -n $n ]] && ((floats + uchars == props)) &&
    (($(head -c "$header" "$file" | grep -c '^element ') == 1)); then
    ((size == header + n * (floats * 4 + uchars)))
  else
    [[ -n $n ]] && ((size > header))
  fi
}

# --- the commands -----------------------------------------------------------
# run_args COMMAND RUN_DIR: the command line in `args`; `pristine` its database.
run_args() {
  local db=$2/db/database.db
  case $1 in
    mapper)
      args=("$mapper" --database_path "$db" --image_path "$dataset/images"
        --lidar_path "$dataset/lidar" --rig_config "$dataset/rig.json" --output_path "$2/out"
        --num_threads 2 --BundleAdjustment.max_num_rounds 1 --Validation.revalidate 0)
      pristine=$scene/pristine_matched/database.db ;;
    filter_pairs)
      args=("$mapper" filter_pairs --database_path "$db" --rig_config "$dataset/rig.json"
        --motions_path "$scene/motions.csv" --lidar_path "$dataset/lidar"
        --output_path "$2/validation.csv" --num_threads 2 --reject_unvalidated)
      pristine=$scene/pristine_matched/database.db ;;
    apply_rig)
      args=("$mapper" apply_rig --database_path "$db" --rig_config "$dataset/rig.json")
      pristine=$scene/pristine_guessed/database.db ;;
  esac
}

new_run() {  # COMMAND RUN_DIR: fresh database copy, no output, empty logs
  rm -rf "$2"
  mkdir -p "$2/db"
  run_args "$1" "$2"
  cp "$pristine" "$2/db/database.db"
  : > "$2/out.log"
  : > "$2/err.log"
}

declare -A pristine_hash updated_hash duration
ref_models=0
declare -a ref_files ref_cameras ref_images ref_points2D ref_points3D

# The mapper's output folder OUT after a run. Sets out_state to none (no
# numbered model), complete (every model and report.json) or models (complete
# models, no report.json yet), out_temps to the temporaries left; returns 1
# (with out_error) when it is anything else.
check_output() {
  local out=$1 entry name k m f models=() has_report=0 has_html=0 n_expected
  out_state=none out_temps=0 out_error="" out_notes=""
  [[ -e $out ]] || return 0
  [[ -d $out ]] || { out_error="$out is not a folder"; return 1; }
  shopt -s nullglob dotglob
  local entries=("$out"/*)
  shopt -u nullglob dotglob
  for entry in "${entries[@]}"; do
    name=${entry##*/}
    if [[ $name =~ ^[0-9]+$ ]]; then
      models+=("$name")
    elif [[ $name == report.json ]]; then
      has_report=1
    elif [[ $name == report.html ]]; then
      has_html=1
    elif [[ $name == report.json.tmp || $name == report.html.tmp || $name =~ ^\.[0-9]+\.writing$ || $name =~ ^\.[0-9]+\.writing\.tmp- ]]; then
      out_temps=$((out_temps + 1))
    else
      out_error="unexpected entry $name in the output folder"
      return 1
    fi
  done
  ((${#models[@]} > 0 || has_report)) || return 0
  # Models are written in order: OUT/0 .. OUT/m-1, at most the reference's.
  n_expected=${#models[@]}
  ((n_expected <= ref_models)) || { out_error="${#models[@]} models, the full run wrote $ref_models"; return 1; }
  for ((k = 0; k < n_expected; k++)); do
    m=$out/$k
    [[ -d $m ]] || { out_error="models ${models[*]} are not OUT/0..OUT/$((n_expected - 1))"; return 1; }
    local have want
    have=$(find "$m" -mindepth 1 -maxdepth 1 -printf '%f\n' | sort | tr '\n' ' ')
    want=${ref_files[k]}
    [[ $have == "$want" ]] || { out_error="OUT/$k holds [$have], a full run's [$want]"; return 1; }
    for f in $want; do
      [[ -s $m/$f ]] || { out_error="OUT/$k/$f is empty"; return 1; }
    done
    local info=$work/model_info.json
    "$mapper" model_info --input_path "$m" > "$info" 2>&1 ||
      { out_error="model_info refuses OUT/$k: $(head -3 "$info")"; return 1; }
    local key value want_value
    for key in cameras images points2D; do
      value=$(info_key "$info" "num_$key")
      case $key in
        cameras) want_value=${ref_cameras[k]} ;;
        images) want_value=${ref_images[k]} ;;
        points2D) want_value=${ref_points2D[k]} ;;
      esac
      [[ $value == "$want_value" ]] ||
        { out_error="OUT/$k has num_$key '$value', a full run $want_value"; return 1; }
    done
    value=$(info_key "$info" num_points3D)
    ((value > 0)) || { out_error="OUT/$k has no 3D points"; return 1; }
    [[ $value == "${ref_points3D[k]}" ]] ||
      out_notes+="OUT/$k has $value points, the reference ${ref_points3D[k]} (runs differ in floating point); "
    "$colmap" model_analyzer --path "$m" > "$work/analyzer.log" 2>&1 ||
      { out_error="colmap model_analyzer fails on OUT/$k: $(tail -3 "$work/analyzer.log")"; return 1; }
    if [[ -e $m/lidar_cloud.ply ]] && ! ply_ok "$m/lidar_cloud.ply"; then
      out_error="OUT/$k/lidar_cloud.ply is shorter or longer than its header says"
      return 1
    fi
    if [[ -e $m/rig.json ]] && ! json_ok "$m/rig.json"; then
      out_error="OUT/$k/rig.json is not whole JSON"
      return 1
    fi
  done
  if ((has_html)); then
    ((has_report)) || { out_error="report.html without report.json"; return 1; }
    html_ok "$out/report.html" || { out_error="report.html is not whole"; return 1; }
  fi
  if ((has_report)); then
    ((n_expected == ref_models)) ||
      { out_error="report.json beside $n_expected of the $ref_models models"; return 1; }
    json_ok "$out/report.json" || { out_error="report.json is not whole JSON"; return 1; }
    out_state=complete
  else
    out_state=models
  fi
  return 0
}

# DB_STATE of the database in RUN_DIR/db: untouched / updated; 1 with db_error.
check_db() {
  local cmd=$1 dir=$2/db h extra
  db_error="" db_state="" db_leftover=""
  extra=$(find "$dir" -mindepth 1 -maxdepth 1 -printf '%f\n' | grep -v -x -e database.db \
    -e database.db-wal -e database.db-shm -e database.db-journal || true)
  [[ -z $extra ]] || { db_error="unexpected files beside the database: $extra"; return 1; }
  [[ -s $dir/database.db-wal ]] && db_leftover+="wal "
  [[ -s $dir/database.db-journal ]] && db_leftover+="journal "
  if ! h=$(db_hash "$dir/database.db"); then
    db_error="the database does not open whole: $h"
    return 1
  fi
  if [[ -s $dir/database.db-journal ]]; then
    db_error="a hot journal is left after sqlite3 opened the database"
    return 1
  fi
  if [[ $h == "${pristine_hash[$cmd]}" ]]; then
    db_state=untouched
  elif [[ $h == "${updated_hash[$cmd]}" ]]; then
    db_state=updated
  else
    db_error="the database is neither the pristine one nor the fully updated one (content $h)"
    return 1
  fi
}

# --- the reference runs -----------------------------------------------------
# The late part of a run, where the writes are, begins with a line in its
# log: the mapper's output stage, filter_pairs' last progress line (the marks
# and the table follow it); apply_rig has none (its second half is taken).
ref_err_size=0
marker_seen() {  # COMMAND RUN_DIR
  case $1 in
    mapper) grep -q '^\[6/6\] output' "$2/out.log" ;;
    filter_pairs) (($(stat -c %s "$2/err.log") >= ref_err_size)) ;;
    *) return 1 ;;
  esac
}
declare -A marker_name=([mapper]="the output stage began" [filter_pairs]="the last progress line")

# Runs COMMAND to completion in the background, noting when its late part
# began; fills duration, late_length and the hashes.
declare -A late_length
reference() {
  local cmd=$1 r=$work/$1/reference t0 t_end t_late="" err_size=0 size status=0
  new_run "$cmd" "$r"
  local h
  h=$(db_hash "$pristine") || die "$pristine: $h"
  pristine_hash[$cmd]=$h
  now_us
  t0=$_now
  "${args[@]}" > "$r/out.log" 2> "$r/err.log" &
  bg_pid=$!
  while kill -0 "$bg_pid" 2> /dev/null; do
    now_us
    case $cmd in
      mapper)
        if [[ -z $t_late ]] && marker_seen mapper "$r"; then t_late=$((_now - t0)); fi ;;
      filter_pairs)
        size=$(stat -c %s "$r/err.log")
        if ((size != err_size)); then err_size=$size; t_late=$((_now - t0)); fi ;;
    esac
    sleep_us 2000
  done
  wait "$bg_pid" || status=$?
  bg_pid=""
  now_us
  t_end=$((_now - t0))
  ((status == 0)) || { tail -20 "$r/err.log"; die "$cmd: the full run failed (status $status)"; }
  [[ $cmd != filter_pairs ]] || ref_err_size=$(stat -c %s "$r/err.log")
  if [[ -z $t_late ]] || ((t_late >= t_end)); then t_late=$((t_end / 2)); fi
  late_length[$cmd]=$((t_end - t_late))
  # Fast commands: the shortest of three runs, so that most kills hit one.
  if ((t_end < 2000000)); then
    local t
    for _ in 1 2; do
      new_run "$cmd" "$work/$cmd/timing"
      now_us
      t=$_now
      "${args[@]}" > /dev/null 2>&1 || die "$cmd: a timing run failed"
      now_us
      t=$((_now - t))
      ((t < t_end)) && t_end=$t
    done
    rm -rf "$work/$cmd/timing"
  fi
  duration[$cmd]=$t_end
  h=$(db_hash "$r/db/database.db") || die "$cmd: the full run's database: $h"
  updated_hash[$cmd]=$h
  "$mapper" database_info --database_path "$pristine" > "$work/$cmd.info_untouched" ||
    die "database_info on $pristine"
  "$mapper" database_info --database_path "$r/db/database.db" > "$work/$cmd.info_updated" ||
    die "database_info on the full run's database"
  case $cmd in
    mapper)
      [[ ${updated_hash[$cmd]} == "${pristine_hash[$cmd]}" ]] ||
        fail "mapper: a full run changed the database (it opens it read-only)"
      local k
      ref_models=0
      while [[ -d $r/out/$ref_models ]]; do ref_models=$((ref_models + 1)); done
      ((ref_models > 0)) || die "mapper: the full run wrote no model"
      [[ -s $r/out/report.json ]] || die "mapper: the full run wrote no report.json"
      for ((k = 0; k < ref_models; k++)); do
        ref_files[k]=$(find "$r/out/$k" -mindepth 1 -maxdepth 1 -printf '%f\n' | sort | tr '\n' ' ')
        "$mapper" model_info --input_path "$r/out/$k" > "$r/info$k" || die "model_info on the reference"
        ref_cameras[k]=$(info_key "$r/info$k" num_cameras)
        ref_images[k]=$(info_key "$r/info$k" num_images)
        ref_points2D[k]=$(info_key "$r/info$k" num_points2D)
        ref_points3D[k]=$(info_key "$r/info$k" num_points3D)
      done
      check_output "$r/out" || die "mapper: the full run's output fails the checks: $out_error"
      [[ $out_state == complete ]] || die "mapper: the full run's output is $out_state"
      echo "crash_safety: mapper: full run $(secs "$t_end") s, its output stage the last" \
        "$(secs "${late_length[$cmd]}") s; $ref_models model(s), OUT/0: ${ref_images[0]} images," \
        "${ref_points3D[0]} points [${ref_files[0]% }]" ;;
    filter_pairs | apply_rig)
      [[ ${updated_hash[$cmd]} != "${pristine_hash[$cmd]}" ]] ||
        die "$cmd: a full run leaves the database as it was; nothing to test"
      [[ $cmd == apply_rig ]] || cp "$r/validation.csv" "$work/reference_validation.csv"
      echo "crash_safety: $cmd: full run $(secs "$t_end") s, late part $(secs "${late_length[$cmd]}") s:" \
        "$(grep -E 'marked|cameras set' "$r/out.log" | sed "s#$r/db/##")" ;;
  esac
  rm -rf "$r"
}

# --- the kills ----------------------------------------------------------------
# Half of the kills after a time uniform in [0, D] (D the full run's
# duration), half in the late part: uniform over its length after the
# marker line appeared in the run's own log (or over [D/2, D] without one).
# A run that had finished before its kill at t shows that runs take less
# than t: D (or the late length) is lowered to t, so that later kills hit.
declare -A refusals
kill_runs() {
  local cmd=$1 attempts=0 live=0 finished=0 bad=0 untouched=0 updated=0 late_kills=0
  local none=0 complete=0 no_report=0 temps=0 wal=0 rerun_ok=0 rerun_refused=0 notes=0
  local D=${duration[$1]} W=${late_length[$1]}
  refusals=()
  while ((live < kills && attempts < 4 * kills)); do
    attempts=$((attempts + 1))
    local r=$work/$cmd/run$attempts t status=0 what="" u late mode when
    u=$(((RANDOM << 15) | RANDOM))
    late=$((RANDOM % 2))
    new_run "$cmd" "$r"
    "${args[@]}" > "$r/out.log" 2> "$r/err.log" &
    bg_pid=$!
    if ((late)) && [[ -n ${marker_name[$cmd]:-} ]]; then
      mode=marker
      while kill -0 "$bg_pid" 2> /dev/null && ! marker_seen "$cmd" "$r"; do sleep_us 1000; done
      t=$((W * u / 1073741824))
      when="$(secs "$t") s after ${marker_name[$cmd]}"
    elif ((late)); then
      mode=half
      t=$((D / 2 + (D - D / 2) * u / 1073741824))
      when="after $(secs "$t") s"
    else
      mode=whole
      t=$((D * u / 1073741824))
      when="after $(secs "$t") s"
    fi
    sleep_us "$t"
    kill_child "$bg_pid"
    wait "$bg_pid" 2> /dev/null || status=$?
    bg_pid=""
    ((late)) && late_kills=$((late_kills + 1))
    if ((status == 0)); then
      if [[ $mode == marker ]]; then ((t < W)) && W=$t; else ((t < D)) && D=$t; fi
    fi
    local where
    where="$cmd run $attempts (SEED=$seed, kill $when"
    case $status in
      137) live=$((live + 1)); where+=", killed)" ;;
      0) finished=$((finished + 1)); where+=", had finished)" ;;
      *) where+=", status $status)"
         what="the command failed by itself: $(tail -3 "$r/err.log" | tr '\n' ' ')" ;;
    esac
    # The state the kill left, kept for the rerun before sqlite3 recovers it.
    # and what the project's read-only reader (database_info) makes of it.
    local ro_status=0
    if [[ $cmd != mapper ]]; then
      cp -a "$r/db" "$r/db_killed"
      cp -a "$r/db" "$r/db_ro"
      "$mapper" database_info --database_path "$r/db_ro/database.db" > "$r/ro_info.json" \
        2> "$r/ro_info.err" || ro_status=$?
    fi
    if [[ -z $what ]]; then
      if check_db "$cmd" "$r"; then
        [[ $db_state == untouched ]] && untouched=$((untouched + 1))
        [[ $db_state == updated ]] && updated=$((updated + 1))
        [[ -n $db_leftover ]] && wal=$((wal + 1))
        ((status == 0)) && [[ $db_state != updated && $cmd != mapper ]] &&
          what="finished, but the database is untouched"
      else
        what=$db_error
      fi
    fi
    if [[ -z $what && $cmd != mapper ]]; then
      if ((ro_status != 0)); then
        what="database_info (read-only) fails on the killed database: $(head -2 "$r/ro_info.err")"
      elif ! cmp -s "$r/ro_info.json" "$work/$cmd.info_$db_state"; then
        what="database_info (read-only) on the killed database: $(tr -d ' \n' < "$r/ro_info.json"),"
        what+=" sqlite3 recovers it to the $db_state state: $(tr -d ' \n' < "$work/$cmd.info_$db_state")"
      fi
    fi
    if [[ -z $what && $cmd == filter_pairs ]]; then
      if [[ -e $r/validation.csv ]]; then
        if [[ $db_state != updated ]]; then
          what="a validation table beside an unmarked database"
        elif ! cmp -s "$r/validation.csv" "$work/reference_validation.csv"; then
          what="the validation table differs from the full run's"
        fi
      elif ((status == 0)); then
        what="finished without the validation table"
      fi
      if [[ -z $what && -e $r/validation.html ]]; then
        if [[ ! -e $r/validation.csv ]]; then
          what="validation.html without the validation table"
        elif ! html_ok "$r/validation.html"; then
          what="validation.html is not whole"
        fi
      fi
      local leftover
      leftover=$(find "$r" -mindepth 1 -maxdepth 1 -printf '%f\n' | grep -v -x -e db -e db_killed \
        -e db_ro -e ro_info.json -e ro_info.err -e out.log -e err.log -e validation.csv -e validation.csv.tmp \
        -e validation.html -e validation.html.tmp || true)
      [[ -z $what && -n $leftover ]] && what="unexpected files: $leftover"
    fi
    if [[ -z $what && $cmd == mapper ]]; then
      if check_output "$r/out"; then
        case $out_state in
          none) none=$((none + 1)) ;;
          complete) complete=$((complete + 1)) ;;
          models) complete=$((complete + 1)); no_report=$((no_report + 1)) ;;
        esac
        ((out_temps > 0)) && temps=$((temps + 1))
        [[ -n $out_notes ]] && { notes=$((notes + 1)); echo "crash_safety: note: $where: $out_notes"; }
        ((status == 0)) && [[ $out_state != complete ]] && what="finished, but the output is $out_state"
      else
        what=$out_error
      fi
    fi
    # Run again on what the kill left: it works, or refuses with a message.
    if [[ -z $what ]]; then
      local rs=0 rerun_dir=$r
      if [[ $cmd == mapper ]]; then
        run_args "$cmd" "$r"
      else
        rm -rf "$r/db"
        mv "$r/db_killed" "$r/db"
        run_args "$cmd" "$r"
      fi
      "${args[@]}" > "$rerun_dir/rerun.out" 2> "$rerun_dir/rerun.err" || rs=$?
      if ((rs == 0)); then
        rerun_ok=$((rerun_ok + 1))
        if [[ $cmd == mapper ]]; then
          if ! check_output "$r/out"; then
            what="the rerun's output fails: $out_error"
          elif [[ $out_state != complete ]]; then
            what="the rerun finished, its output is $out_state"
          fi
        else
          if ! check_db "$cmd" "$r"; then
            what="after the rerun: $db_error"
          elif [[ $db_state != updated ]]; then
            what="the rerun finished, the database is $db_state"
          elif [[ $cmd == filter_pairs ]] && ! cmp -s "$r/validation.csv" "$work/reference_validation.csv"; then
            what="the rerun's validation table differs from the full run's"
          fi
        fi
      elif ((rs < 128)) && grep -q '^error: ' "$rerun_dir/rerun.err"; then
        rerun_refused=$((rerun_refused + 1))
        local message
        message=$(grep -m1 '^error: ' "$rerun_dir/rerun.err" | sed "s#$r/##g; s#$r#RUN#g")
        refusals[$message]=$((${refusals[$message]:-0} + 1))
      else
        what="the rerun on what the kill left failed with status $rs: $(tail -3 "$rerun_dir/rerun.err" | tr '\n' ' ')"
      fi
    fi
    if [[ -n $what ]]; then
      bad=$((bad + 1))
      fail "$where: $what"
      echo "crash_safety:   run folder:"
      (cd "$r" && find . -printf '    %p %s\n' | sort | head -40)
      for log in out.log err.log rerun.out rerun.err; do
        [[ -s $r/$log ]] && { echo "crash_safety:   $log (tail):"; tail -5 "$r/$log" | sed 's/^/    /'; }
      done
    fi
    rm -rf "$r"
  done
  local timing="$late_kills of the kills in the late part; windows at the end: whole run"
  timing+=" $(secs "$D") s, late part $(secs "$W") s"
  if [[ $cmd == mapper ]]; then
    echo "crash_safety: mapper: $attempts kills, $live live, $bad bad (untouched $none, complete $complete)"
    echo "crash_safety:   mapper: $timing"
    echo "crash_safety:   mapper: $finished had finished before the kill; $no_report of the complete" \
      "without report.json yet; temporaries left by $temps; database untouched $untouched of" \
      "$attempts; a rerun on the same output folder: $rerun_ok ran to a complete model," \
      "$rerun_refused refused"
  else
    echo "crash_safety: $cmd: $attempts kills, $live live, $bad bad (untouched $untouched, updated $updated)"
    echo "crash_safety:   $cmd: $timing"
    echo "crash_safety:   $cmd: $finished had finished before the kill; a -wal/-journal with" \
      "content left by $wal (recovered by sqlite3); a rerun on the killed database: $rerun_ok" \
      "reached the full run's state, $rerun_refused refused"
  fi
  local message
  for message in "${!refusals[@]}"; do
    echo "crash_safety:   $cmd rerun refused ${refusals[$message]}x: $message"
  done
  if ((live < kills)); then
    fail "$cmd: only $live of $attempts kills hit a live process (wanted $kills)"
  fi
}

for cmd in mapper filter_pairs apply_rig; do
  reference "$cmd"
  kill_runs "$cmd"
done

now_us
echo "crash_safety: $((failures)) failure(s), $(secs $((_now - test_start))) s (SEED=$seed)"
((failures == 0)) || exit 1
echo "PASS: killed commands leave the database whole and no partial model"
