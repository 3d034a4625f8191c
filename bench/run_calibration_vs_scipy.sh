#!/usr/bin/env bash
# Runs the sensor-calibration benchmark against scipy in one go:
#   1. the tool simulates the paper's bench (seed 1) and writes the problem file once;
#   2. criterion times the tool's full calibration (crates/host-cli/benches/calibration.rs);
#   3. a venv with numpy and scipy times scipy.optimize.least_squares(method="lm") on the same
#      problem and prints the ratio.
# Usage: bench/run_calibration_vs_scipy.sh   (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/bench-calibration
mkdir -p "$out"
cargo run --release -q -p tscal -- simulate sensor --seed 1 --out "$out/sensor" > /dev/null
cargo run --release -q -p tscal -- calibrate sensor "$out/sensor/dataset.json" --keep-outliers \
    --out "$out/cal.json" --write-problem "$out/problem.json" > /dev/null
cargo bench -q -p tscal --bench calibration -- sensor_calibration_208_25/least_squares
if [ ! -x "$out/venv/bin/python" ]; then
    python3 -m venv "$out/venv"
    "$out/venv/bin/pip" install -q numpy scipy
fi
"$out/venv/bin/python" bench/calibration_vs_scipy.py "$out/problem.json" \
    target/criterion/sensor_calibration_208_25/least_squares/new/estimates.json
