#!/usr/bin/env bash
# The N-theodolite bundle-adjustment benchmark against scipy in one go, written into
# BENCHMARKS.md (section `peers-ntheo`):
#   1. the tool simulates [W]'s setup (seed 1) and writes the problem file once;
#   2. criterion times the tool's adjustment on the same files (crates/ntheo/benches/ntheo.rs);
#   3. the venv bench/.venv (made by bench/venv.sh on first use) times
#      scipy.optimize.least_squares (lm and trf) on the same problem and prints the ratio.
# Usage: bash bench/run_ntheo_vs_scipy.sh   (from anywhere; honours CARGO_TARGET_DIR)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
out="$target/bench-ntheo"
mkdir -p "$out"
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
cargo run --release -q -p tscal -- simulate ntheo --seed 1 --out-dir "$out/sim" > /dev/null
cargo run --release -q -p tscal -- ntheo calibrate "$out/sim/calibration-aims.json" \
    --stations "$out/sim/left.json" "$out/sim/right.json" \
    --out "$out/system.json" --write-problem "$out/problem.json" > /dev/null
NTHEO_BENCH_DIR="$out/sim" cargo bench -q -p tscal-ntheo --bench ntheo -- ntheo_bundle
source "$repo/bench/venv.sh"
"$venv/bin/python" bench/ntheo_vs_scipy.py "$out/problem.json" \
    "$target/criterion/ntheo_bundle/adjust/new" | tee "$out/table.md"
python3 bench/update_section.py peers-ntheo BENCHMARKS.md \
    --command "bash bench/run_ntheo_vs_scipy.sh" --load-start "$load_start" < "$out/table.md"
