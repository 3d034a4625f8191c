#!/usr/bin/env bash
# tscal's virtual instruments against independent third-party implementations, in one go:
#   1. the virtual TS15 driven by GeoComPy 1.0 (bench/geocompy/run.sh: a perfect station and one
#      with every quirk);
#   2. the virtual Modbus RTU inclinometer read by pymodbus 3.16 and minimalmodbus 2.1 (8N1: a
#      pseudo-terminal carries no parity bit);
#   3. the virtual Zaber table (unreferenced at power-up) detected, homed, moved and read by
#      Zaber's own zaber-motion 10.3.
# Installs them in bench/.venv-instruments on first use (PyPI); exits non-zero on the first
# reply a peer cannot decode.
#
#   bash bench/instruments/run.sh      # from anywhere; honours CARGO_TARGET_DIR
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
venv="$repo/bench/.venv-instruments"
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet "geocompy==1.0.0" "pymodbus==3.16.3" "minimalmodbus==2.1.1" \
    "zaber-motion==10.3.0" "pyserial==3.5"
"$venv/bin/python" -c 'import importlib.metadata as m; print(", ".join(f"{p} {m.version(p)}" for p in ("geocompy", "pymodbus", "minimalmodbus", "zaber-motion", "pyserial")))'
bash "$repo/bench/geocompy/run.sh"
cargo build --quiet -p tscal-sim --example virtual_ts15 --manifest-path "$repo/Cargo.toml"
target="${CARGO_TARGET_DIR:-$repo/target}"
for instrument in inclinometer table; do
    echo "== virtual $instrument"
    # The instrument serves until its stdin closes: feed it from a pipe held open meanwhile.
    coproc device { "$target/debug/examples/virtual_ts15" "--$instrument"; }
    read -r path <&"${device[0]}"
    status=0
    "$venv/bin/python" "$repo/bench/instruments/drive_$instrument.py" "$path" || status=$?
    exec {device[1]}>&-
    wait "$device_PID" || true
    if [[ $status -ne 0 ]]; then exit "$status"; fi
done
