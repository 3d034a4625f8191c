#!/usr/bin/env bash
# tscal's virtual TS15 driven by GeoComPy 1.0 (an independent GeoCOM client) over a
# pseudo-terminal, once as a perfect station and once with every quirk it can show
# (decimals, repeat codes, face II, collimation and index errors). Exits non-zero if any
# reply does not decode.
#
#   bash bench/geocompy/run.sh         # creates bench/.venv-instruments on first use
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
venv="$repo/bench/.venv-instruments"
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet "geocompy==1.0.0"
fi
"$venv/bin/python" -c 'import importlib.metadata as m; print("GeoComPy", m.version("geocompy"), "pyserial", m.version("pyserial"))'
cargo build --quiet -p tscal-sim --example virtual_ts15 --manifest-path "$repo/Cargo.toml"
target="${CARGO_TARGET_DIR:-$repo/target}"
for quirks in "" "--decimals --face-two --repeat-rate 0.05 --errors-arcsec 10"; do
    echo "== virtual TS15 ${quirks:-(perfect)}"
    # The station serves until its stdin closes: feed it from a pipe held open meanwhile.
    coproc station { "$target/debug/examples/virtual_ts15" $quirks; }
    read -r path <&"${station[0]}"
    status=0
    "$venv/bin/python" "$repo/bench/geocompy/drive_ts15.py" "$path" $quirks || status=$?
    exec {station[1]}>&-
    wait "$station_PID" || true
    if [[ $status -ne 0 ]]; then exit "$status"; fi
done
