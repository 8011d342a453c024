#!/usr/bin/env bash
# Renders a fault report (report.html) in headless Chromium, offline, and
# writes a screenshot, so a person can check how the page reads.
#
#   scripts/check-report-html.sh DIR/report.html [SCREENSHOT.png] [WIDTHxHEIGHT]
#
# Fails when Chromium is missing, the page fails to render, or the screenshot
# is empty. Network access is disabled: the report must be self-contained.
set -euo pipefail

html=${1:?usage: $0 REPORT.html [SCREENSHOT.png] [WIDTHxHEIGHT]}
shot=${2:-${html%.html}.png}
size=${3:-1400x2400}

chromium=""
for c in chromium chromium-browser google-chrome; do
    if command -v "$c" >/dev/null 2>&1; then chromium=$(command -v "$c"); break; fi
done
[ -n "$chromium" ] || { echo "error: chromium not found (apt-get install chromium)" >&2; exit 1; }
[ -f "$html" ] || { echo "error: $html: no such file" >&2; exit 1; }
if grep -Eq '(src|href)="https?://' "$html"; then
    echo "error: $html loads something from the network" >&2; exit 1
fi

profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
rm -f "$shot"
timeout 120 "$chromium" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --hide-scrollbars \
    --window-size="${size/x/,}" --screenshot="$shot" "file://$(realpath "$html")" \
    >/dev/null 2>&1 || true
[ -s "$shot" ] || { echo "error: chromium wrote no screenshot for $html" >&2; exit 1; }
echo "screenshot: $shot"
