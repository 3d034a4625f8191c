#!/usr/bin/env bash
# The demo's HTML report, opened in headless Chromium as a reader would: no console error, every
# figure loaded, nothing fetched (it opens offline), and a full-page screenshot 1280 px wide.
# First checks that the checker itself fails on a page with a broken figure, a console error and
# a network fetch.
#
# usage: bash .ci/report-browser-check.sh [OUT_DIR]   (default target/report-browser-check)
#
# Installs Debian's chromium (and a font for the page's text) when missing; uses the tscal
# binary at $TSCAL, else target/debug/tscal, else builds it. The screenshot is OUT_DIR/report.png;
# docs/report-demo.png is a copy of it (refresh it with
# `bash .ci/report-browser-check.sh && cp target/report-browser-check/report.png docs/report-demo.png`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

log() { printf 'report-browser-check: %s\n' "$*" >&2; }
started_s=$(date +%s)

out=${1:-target/report-browser-check}
mkdir -p "$out"

packages=(chromium fonts-dejavu-core)
if ! command -v chromium >/dev/null || [[ ! -d /usr/share/fonts/truetype/dejavu ]]; then
    log "installing ${packages[*]}"
    sudo_cmd=()
    [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
    export DEBIAN_FRONTEND=noninteractive
    # Another install (the firmware toolchain's) may hold the lock: wait for it.
    "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=900 update
    "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=900 install -y --no-install-recommends "${packages[@]}"
fi
chromium=$(command -v chromium)
log "chromium ready after $(($(date +%s) - started_s)) s: $("$chromium" --version 2>/dev/null)"

tscal=${TSCAL:-target/debug/tscal}
if [[ ! -x $tscal ]]; then
    log "building tscal"
    cargo build -q -p tscal
    tscal=target/debug/tscal
fi

# The checker must fail on a page with a broken figure, a console error and a fetch.
cat >"$out/broken.html" <<'EOF'
<!DOCTYPE html><html><head><meta charset="utf-8"><title>broken</title></head><body>
<figure id="missing"><img src="data:image/png;base64,bm90IGEgUE5H" alt="not a PNG"></figure>
<link rel="stylesheet" href="http://127.0.0.1:9/fetched.css">
<script>console.error("deliberate")</script></body></html>
EOF
if python3 .ci/report_browser_check.py "$chromium" "$out/broken.html" "$out/broken.png" >"$out/broken.log"; then
    cat "$out/broken.log"
    log "the checker passed a page with a broken figure and a console error"
    exit 1
fi
grep -q "figure missing did not load" "$out/broken.log" && grep -q "console error" "$out/broken.log" &&
    grep -q "fetched http://127.0.0.1:9/fetched.css" "$out/broken.log" || {
    cat "$out/broken.log"
    log "the checker did not name the broken figure, the console error and the fetch"
    exit 1
}

"$tscal" demo --report "$out/demo" --force >"$out/demo.log"
python3 .ci/report_browser_check.py "$chromium" "$out/demo/report.html" "$out/report.png" 1280
log "passed in $(($(date +%s) - started_s)) s"
