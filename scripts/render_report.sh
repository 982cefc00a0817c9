#!/usr/bin/env bash
# Renders report.html files into PNG pictures with a real browser (Debian's
# Chromium, headless; installed here when missing), for docs/ and for
# looking at a report without a display: the page at 1150 px wide, as tall
# as it is (the blank below it trimmed).
# Usage: bash scripts/render_report.sh REPORT.html OUT.png [REPORT.html OUT.png ...]
set -euo pipefail
if (($# < 2 || $# % 2 != 0)); then
  echo "usage: bash scripts/render_report.sh REPORT.html OUT.png [REPORT.html OUT.png ...]" >&2
  exit 2
fi
if ! command -v chromium >/dev/null 2>&1; then
  echo "render_report: installing Debian's chromium"
  sudo_cmd=()
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium >/dev/null
fi
command -v convert >/dev/null 2>&1 || { echo "render_report: ImageMagick's convert is missing (scripts/install_deps.sh installs it)" >&2; exit 1; }
while (($# > 0)); do
  html=$1 png=$2
  shift 2
  [[ -f $html ]] || { echo "render_report: $html: no such file" >&2; exit 1; }
  tmp=$(mktemp -d)
  chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --no-first-run \
    --user-data-dir="$tmp/profile" --window-size=1150,9000 \
    --screenshot="$tmp/page.png" "file://$(realpath "$html")" >"$tmp/log" 2>&1 ||
    { echo "render_report: chromium failed on $html:" >&2; tail -5 "$tmp/log" >&2; rm -rf "$tmp"; exit 1; }
  convert "$tmp/page.png" -background white -gravity north -trim +repage -bordercolor white \
    -border 12 "$png"
  rm -rf "$tmp"
  echo "$html -> $png ($(identify -format '%wx%h' "$png"))"
done
