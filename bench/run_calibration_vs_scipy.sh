#!/usr/bin/env bash
# Runs the sensor-calibration benchmark against scipy in one go:
#   1. the tool simulates the paper's bench (seed 1) and writes the problem file once;
#   2. criterion times the tool's full calibration (crates/host-cli/benches/calibration.rs);
#   3. scipy.optimize.least_squares, method="lm" and method="trf", on the same problem, in the
#      peers' venv (bench/.venv, created as bench/peers/run.sh does if missing): final costs
#      against the tool's, median and spread of the times, ratios.
# Usage: bench/run_calibration_vs_scipy.sh   (from anywhere)
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/bench-calibration
venv=bench/.venv
mkdir -p "$out"
cargo run --release -q -p tscal -- simulate sensor --seed 1 --out "$out/sensor" > /dev/null
cargo run --release -q -p tscal -- calibrate sensor "$out/sensor/dataset.json" --keep-outliers \
    --out "$out/cal.json" --write-problem "$out/problem.json" > /dev/null
cargo bench -q -p tscal --bench calibration -- sensor_calibration_208_25/least_squares
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy scipy opencv-python-headless
fi
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
"$venv/bin/python" bench/calibration_vs_scipy.py "$out/problem.json" \
    target/criterion/sensor_calibration_208_25/least_squares/new/estimates.json
