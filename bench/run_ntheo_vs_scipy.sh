#!/usr/bin/env bash
# Runs the N-theodolite bundle-adjustment benchmark against scipy in one go:
#   1. the tool simulates [W]'s setup (seed 1) and writes the problem file once;
#   2. criterion times the tool's adjustment on the same files (crates/host-cli/benches/ntheo.rs);
#   3. the venv bench/.venv (numpy, scipy; made as bench/peers/run.sh makes it) times
#      scipy.optimize.least_squares (lm and trf) on the same problem and prints the ratio.
# Usage: bench/run_ntheo_vs_scipy.sh   (from anywhere)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
out="$target/bench-ntheo"
venv=bench/.venv
mkdir -p "$out"
cargo run --release -q -p tscal -- simulate ntheo --seed 1 --out-dir "$out/sim" > /dev/null
cargo run --release -q -p tscal -- ntheo calibrate "$out/sim/calibration-aims.json" \
    --stations "$out/sim/left.json" "$out/sim/right.json" \
    --out "$out/system.json" --write-problem "$out/problem.json" > /dev/null
NTHEO_BENCH_DIR="$out/sim" cargo bench -q -p tscal --bench ntheo -- ntheo_bundle
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy scipy
fi
"$venv/bin/python" bench/ntheo_vs_scipy.py "$out/problem.json" \
    "$target/criterion/ntheo_bundle/adjust/new"
