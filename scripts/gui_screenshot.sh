#!/usr/bin/env bash
# Opens a model in COLMAP's own GUI under Xvfb and saves a screenshot: the
# check that `colmap gui --import_path OUT/0` starts on our output.
#   bash scripts/gui_screenshot.sh MODEL DATABASE IMAGES OUTPUT.png [SECONDS]
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "usage: $0 MODEL DATABASE IMAGES OUTPUT.png [SECONDS]" >&2
  exit 2
fi
model=$1 database=$2 images=$3 output=$4 wait=${5:-25}
for path in "$model" "$database" "$images"; do
  [ -e "$path" ] || { echo "gui_screenshot: $path does not exist" >&2; exit 1; }
done
raw=$(mktemp --suffix .png)
xvfb-run -a -s "-screen 0 1280x800x24" bash -c "
  colmap gui --import_path '$model' --database_path '$database' --image_path '$images' \
    > '$output.log' 2>&1 &
  sleep $wait
  import -window root '$raw'
  kill %1 || true"
# COLMAP's window is 1024x600 at the top left of the screen.
convert "$raw" -crop 1024x600+0+0 +repage "$output"
rm -f "$raw"
echo "gui_screenshot: $output (COLMAP's log: $output.log)"
