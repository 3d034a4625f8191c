#!/usr/bin/env bash
# The sensor-calibration benchmark against scipy in one go, written into BENCHMARKS.md (section
# `peers-calibration`):
#   1. the tool simulates the paper's bench (seed 1) and writes the problem file once;
#   2. criterion times the tool's full calibration (crates/calibration/benches/calibration.rs);
#   3. scipy.optimize.least_squares, method="lm" and method="trf", on the same problem, in the
#      peers' venv (bench/.venv, made by bench/venv.sh on first use): final costs
#      against the tool's, median and spread of the times, ratios.
# Usage: bash bench/run_calibration_vs_scipy.sh   (from anywhere; honours CARGO_TARGET_DIR)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
out="$target/bench-calibration"
mkdir -p "$out"
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
cargo run --release -q -p tscal -- simulate sensor --seed 1 --out "$out/sensor" > /dev/null
cargo run --release -q -p tscal -- calibrate sensor "$out/sensor/dataset.json" --keep-outliers \
    --out "$out/cal.json" --write-problem "$out/problem.json" > /dev/null
cargo bench -q -p tscal-calibration --bench calibration -- sensor_calibration_208_25/least_squares
source "$repo/bench/venv.sh"
"$venv/bin/python" bench/calibration_vs_scipy.py "$out/problem.json" \
    "$target/criterion/sensor_calibration_208_25/least_squares/new/estimates.json" | tee "$out/table.md"
python3 bench/update_section.py peers-calibration BENCHMARKS.md \
    --command "bash bench/run_calibration_vs_scipy.sh" --load-start "$load_start" < "$out/table.md"
