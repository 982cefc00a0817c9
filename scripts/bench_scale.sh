#!/usr/bin/env bash
# The scale benchmark of issue 13: a generated survey of N stations taken
# through the whole pipeline, each stage timed, with COLMAP's own mapper on the
# same database; one Markdown table (WORK_DIR/table.md).
#
#   bash scripts/bench_scale.sh N [WORK_DIR]
#
# Stages (wall time and peak memory of each, from /usr/bin/time):
#   generate    colmap_lidar_synth: N stations (--trajectory TRAJECTORY,
#               --seed SEED, WIDTHxHEIGHT, SYNTH_OPTIONS); not part of the
#               end-to-end time
#   extract     colmap_lidar_mapper extract_and_match --pair_selection none
#               (COLMAP's feature_extractor, the rig's intrinsics)
#   select      colmap_lidar_mapper select_pairs (the pairs from the scans)
#   match       colmap matches_importer --match_type pairs on that list
#   map         colmap_lidar_mapper on a copy of the matched database
#   colmap      colmap mapper on another copy (intrinsics fixed), for the ratio
#   sample      colmap matches_importer on a copy of the unmatched database
#               with SAMPLE_PAIRS image pairs drawn at random (seed 1): the
#               cost per pair of exhaustive matching, projected onto all
#               (2N)(2N-1)/2 pairs (includes COLMAP's start-up, so slightly
#               high)
# then colmap_lidar_eval of both models against the generator's truth, and
# the selection against the generator's overlap table (station pairs whose
# images share at least 10%).
#
# Settings from the environment (defaults in brackets): TRAJECTORY [loop],
# SEED [7], WIDTH [640], HEIGHT [480], FEATURES [2000] (SIFT features per
# image), SAMPLE_PAIRS [150] (0: no projection), SYNTH_OPTIONS
# ["--lidar_perturbation_deg 0.5 --lidar_perturbation_m 0.02"],
# LIDAR_MAPPER_OPTIONS [], COLMAP_MAPPER [1] (0: no colmap mapper run),
# COLMAP [colmap], BUILD_DIR [build], REUSE_DATA [0] (1: keep an existing
# WORK_DIR/data and its extraction, rerun the rest).
# WORK_DIR defaults to /tmp/colmap_lidar_bench_scale_N; the script replaces
# only what it writes there. Needs python3 and /usr/bin/time (package time).
set -euo pipefail

die() { echo "bench_scale: $*" >&2; exit 1; }

if [ $# -lt 1 ] || [ $# -gt 2 ]; then
  echo "usage: bash scripts/bench_scale.sh N [WORK_DIR]   (env: TRAJECTORY, SEED, FEATURES, ...)" >&2
  exit 2
fi
N=$1
case "$N" in '' | *[!0-9]* | 0 | 1 | 2) die "N must be a number of stations of at least 3, not '$N'" ;; esac
WORK=$(realpath -m -- "${2:-/tmp/colmap_lidar_bench_scale_$N}")
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
TOOLS=$(realpath -m -- "$BUILD_DIR/tools")
TRAJECTORY=${TRAJECTORY:-loop}
SEED=${SEED:-7}
WIDTH=${WIDTH:-640}
HEIGHT=${HEIGHT:-480}
FEATURES=${FEATURES:-2000}
SAMPLE_PAIRS=${SAMPLE_PAIRS:-150}
SYNTH_OPTIONS=${SYNTH_OPTIONS:---lidar_perturbation_deg 0.5 --lidar_perturbation_m 0.02}
LIDAR_MAPPER_OPTIONS=${LIDAR_MAPPER_OPTIONS:-}
COLMAP_MAPPER=${COLMAP_MAPPER:-1}
COLMAP=${COLMAP:-colmap}
REUSE_DATA=${REUSE_DATA:-0}
export QT_QPA_PLATFORM=offscreen

command -v "$COLMAP" > /dev/null || die "'$COLMAP' (COLMAP 3.8) is not installed; run scripts/install_deps.sh"
for tool in colmap_lidar_synth colmap_lidar_mapper colmap_lidar_eval; do
  [ -x "$TOOLS/$tool" ] || die "$TOOLS/$tool is missing; run scripts/build.sh first"
done
command -v python3 > /dev/null || die "python3 is missing (reads the reports and the database)"
[ -x /usr/bin/time ] || die "/usr/bin/time is missing (Debian package 'time'; scripts/install_deps.sh installs it)"
case "$SAMPLE_PAIRS" in *[!0-9]*) die "SAMPLE_PAIRS must be a number, not '$SAMPLE_PAIRS'" ;; esac

DATA="$WORK/data"
mkdir -p "$WORK"
STAGES="$WORK/stages.tsv"
printf 'stage\twall_s\tmax_rss_kb\texit\n' > "$STAGES"
echo "bench_scale: $N stations ($TRAJECTORY, seed $SEED, ${WIDTH}x$HEIGHT), work $WORK ($(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))"

# stage NAME COMMAND...: runs COMMAND (output to WORK/NAME.log), appends its
# wall time, peak memory and exit status to stages.tsv; returns the status.
stage() {
  local name=$1 rc=0
  shift
  echo "== $name ($(date +%H:%M:%S))"
  local t0 t1
  t0=$(date +%s.%N)
  /usr/bin/time -f "%M" -o "$WORK/$name.rss" "$@" > "$WORK/$name.log" 2>&1 || rc=$?
  t1=$(date +%s.%N)
  local wall rss
  wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  rss=$(tail -n 1 "$WORK/$name.rss" 2> /dev/null || true)
  case "$rss" in '' | *[!0-9]*) rss="" ;; esac
  printf '%s\t%s\t%s\t%s\n' "$name" "$wall" "$rss" "$rc" >> "$STAGES"
  echo "   $wall s${rss:+, peak $((rss / 1024)) MiB}, exit $rc (log $WORK/$name.log)"
  return "$rc"
}

# copy_database SRC DST: SRC with its WAL when it holds data.
copy_database() {
  rm -f "$2" "$2-wal" "$2-shm"
  cp "$1" "$2"
  if [ -s "$1-wal" ]; then cp "$1-wal" "$2-wal"; fi
}

# --- generate and extract -------------------------------------------------
if [ "$REUSE_DATA" = 1 ] && [ -f "$WORK/extracted.db" ] && [ -d "$DATA/lidar" ]; then
  echo "== generate, extract: reusing $DATA and $WORK/extracted.db (REUSE_DATA=1)"
  grep -E '^(generate|extract)	' "$WORK/stages_reused.tsv" >> "$STAGES" 2> /dev/null || true
else
  rm -rf "$DATA" "$WORK/extracted.db"
  # shellcheck disable=SC2086
  stage generate "$TOOLS/colmap_lidar_synth" --output_path "$DATA" --num_stations "$N" \
    --trajectory "$TRAJECTORY" --seed "$SEED" --width "$WIDTH" --height "$HEIGHT" \
    $SYNTH_OPTIONS || die "the generator failed; see $WORK/generate.log"
  stage extract "$TOOLS/colmap_lidar_mapper" extract_and_match --dataset_path "$DATA" \
    --database_path "$WORK/extracted.db" --pair_selection none \
    --max_num_features "$FEATURES" || die "feature extraction failed; see $WORK/extract.log"
  grep -E '^(generate|extract)	' "$STAGES" > "$WORK/stages_reused.tsv"
fi

# --- select and match -----------------------------------------------------
copy_database "$WORK/extracted.db" "$WORK/matched.db"
rm -f "$WORK/pairs.txt"
stage select "$TOOLS/colmap_lidar_mapper" select_pairs --database_path "$WORK/matched.db" \
  --lidar_path "$DATA/lidar" --rig_config "$DATA/rig.json" --output_path "$WORK/pairs.txt" \
  || die "select_pairs failed; see $WORK/select.log"
stage match "$COLMAP" matches_importer --database_path "$WORK/matched.db" \
  --match_list_path "$WORK/pairs.txt" --match_type pairs --SiftMatching.use_gpu 0 \
  || die "colmap matches_importer failed; see $WORK/match.log"

# --- map: ours, then COLMAP's, each on its own copy -----------------------
copy_database "$WORK/matched.db" "$WORK/ours.db"
rm -rf "$WORK/ours"
# shellcheck disable=SC2086
stage map "$TOOLS/colmap_lidar_mapper" --database_path "$WORK/ours.db" \
  --image_path "$DATA/images" --lidar_path "$DATA/lidar" --rig_config "$DATA/rig.json" \
  --output_path "$WORK/ours" $LIDAR_MAPPER_OPTIONS \
  || echo "   colmap_lidar_mapper failed; see $WORK/map.log" >&2
rm -rf "$WORK/colmap"
if [ "$COLMAP_MAPPER" = 1 ]; then
  copy_database "$WORK/matched.db" "$WORK/colmap.db"
  mkdir -p "$WORK/colmap"
  stage colmap "$COLMAP" mapper --database_path "$WORK/colmap.db" --image_path "$DATA/images" \
    --output_path "$WORK/colmap" --Mapper.ba_refine_focal_length 0 \
    --Mapper.ba_refine_principal_point 0 --Mapper.ba_refine_extra_params 0 \
    || echo "   colmap mapper failed; see $WORK/colmap.log" >&2
fi

# --- exhaustive matching's cost, from a sample ----------------------------
if [ "$SAMPLE_PAIRS" -gt 0 ]; then
  copy_database "$WORK/extracted.db" "$WORK/sample.db"
  python3 - "$WORK/sample.db" "$SAMPLE_PAIRS" "$WORK/sample_pairs.txt" << 'EOF'
import random, sqlite3, sys
names = sorted(r[0] for r in sqlite3.connect(sys.argv[1]).execute("SELECT name FROM images"))
pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
random.Random(1).shuffle(pairs)
with open(sys.argv[3], "w") as f:
    for a, b in pairs[: int(sys.argv[2])]:
        f.write(f"{a} {b}\n")
EOF
  stage sample "$COLMAP" matches_importer --database_path "$WORK/sample.db" \
    --match_list_path "$WORK/sample_pairs.txt" --match_type pairs --SiftMatching.use_gpu 0 \
    || echo "   the sample matching failed; see $WORK/sample.log" >&2
  rm -f "$WORK/sample.db"
fi

# --- scores ---------------------------------------------------------------
for variant in ours colmap; do
  rm -f "$WORK/$variant.eval.json"
  [ -d "$WORK/$variant" ] || continue
  "$TOOLS/colmap_lidar_eval" --model_path "$WORK/$variant" --ground_truth_path "$DATA/ground_truth" \
    --output_path "$WORK/$variant.eval.json" > "$WORK/$variant.eval.txt" 2>&1 \
    || echo "   colmap_lidar_eval failed on $WORK/$variant; see $WORK/$variant.eval.txt" >&2
done

python3 - "$WORK" "$N" "$SAMPLE_PAIRS" "$TRAJECTORY" "$SEED" << 'EOF' | tee "$WORK/table.md"
import csv, json, os, sys
work, n, sample, trajectory, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
stages = {r["stage"]: r for r in csv.DictReader(open(os.path.join(work, "stages.tsv")), delimiter="\t")}

def wall(s): return float(stages[s]["wall_s"]) if s in stages else None
def rss_mib(s):
    v = stages.get(s, {}).get("max_rss_kb")
    return int(v) / 1024 if v else None
def fmt(v, f="{:.0f}"): return "-" if v is None else f.format(v)

# The selection against the generator's overlap (>= 10% either way).
lines = [l.split() for l in open(os.path.join(work, "pairs.txt")) if l.strip()]
station = lambda name: os.path.splitext(os.path.basename(name))[0]
selected = {tuple(sorted((station(a), station(b)))) for a, b in lines if station(a) != station(b)}
overlapping = set()
for r in csv.DictReader(open(os.path.join(work, "data", "ground_truth", "overlap.csv"))):
    keys = list(r.keys())
    if max(float(r[keys[2]]), float(r[keys[3]])) >= 0.10:
        overlapping.add(tuple(sorted((r[keys[0]], r[keys[1]]))))
num_station_pairs = n * (n - 1) // 2
num_images = 2 * n
all_image_pairs = num_images * (num_images - 1) // 2

print(f"### {n} stations ({trajectory}, seed {seed}): {num_images} images, {num_station_pairs} station pairs\n")
print("| stage | wall (s) | peak memory (MiB) |")
print("| --- | ---: | ---: |")
for s, label in [("generate", "generate (colmap_lidar_synth)"), ("extract", "extract (colmap feature_extractor)"),
                 ("select", "select_pairs"), ("match", "match (colmap matches_importer)"),
                 ("map", "map (colmap_lidar_mapper)"), ("colmap", "colmap mapper, same database")]:
    if s in stages:
        mark = "" if stages[s]["exit"] == "0" else f" (exit {stages[s]['exit']})"
        print(f"| {label}{mark} | {fmt(wall(s), '{:.1f}')} | {fmt(rss_mib(s))} |")
e2e = [s for s in ("extract", "select", "match", "map") if s in stages]
total = sum(wall(s) for s in e2e)
peak = max(rss_mib(s) or 0 for s in e2e)
print(f"| **end to end** (extract, select, match, map) | **{total:.1f}** ({total / 60:.1f} min) | **{peak:.0f}** |\n")
print(f"- selected: {len(selected)} of {num_station_pairs} station pairs "
      f"({100 * len(selected) / num_station_pairs:.1f}%), {len(lines)} image pairs")
if overlapping:
    hit = len(overlapping & selected)
    print(f"- generator's overlapping pairs (>= 10%) selected: {hit} of {len(overlapping)} "
          f"({100 * hit / len(overlapping):.1f}%)")
if "match" in stages and lines:
    print(f"- matching cost of the list: {1000 * wall('match') / len(lines):.0f} ms per image pair")
if sample and "sample" in stages and stages["sample"]["exit"] == "0":
    per_pair = wall("sample") / sample
    print(f"- exhaustive matching, projected from {sample} random pairs ({per_pair * 1000:.0f} ms each): "
          f"{all_image_pairs} pairs, {per_pair * all_image_pairs / 60:.0f} min "
          f"({per_pair * all_image_pairs / max(wall('match'), 1e-9):.1f} x the selected list's matching)")
if "map" in stages and "colmap" in stages:
    print(f"- colmap_lidar_mapper / colmap mapper wall time: {wall('map') / wall('colmap'):.2f}; "
          f"peak memory: {rss_mib('map') / rss_mib('colmap'):.2f}")
for variant, label in [("ours", "colmap_lidar_mapper"), ("colmap", "colmap mapper")]:
    path = os.path.join(work, variant + ".eval.json")
    if not os.path.exists(path):
        print(f"- {label}: no evaluation")
        continue
    e = json.load(open(path))
    text = (f"- {label}: {e['num_models']} model(s), {e['num_distinct_registered']} of "
            f"{e['num_ground_truth_images']} images registered, {e['num_wrong_registrations']} wrong")
    if e["models"] and e["models"][0].get("alignment_determined"):
        m = e["models"][0]
        text += (f"; largest model: rigid ATE {100 * m['rigid']['ate_rmse_m']:.2f} cm, similarity ATE "
                 f"{100 * m['similarity']['ate_rmse_m']:.2f} cm, scale error "
                 f"{100 * m['similarity']['scale_error']:.3f}%")
    print(text)
EOF
