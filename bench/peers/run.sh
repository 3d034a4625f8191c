#!/usr/bin/env bash
# Side-by-side benchmarks of tscal against the tools a metrology engineer would otherwise use
# (OpenCV, NumPy, SciPy), on the same inputs, in one run. Writes the table of the core's work into
# BENCHMARKS.md (section `peers`, with the date, machine, load and commit), then runs the sensor
# calibration's and the N-theodolite bundle's comparisons, which write their own sections.
#
#   bash bench/peers/run.sh            # creates bench/.venv on first use; honours CARGO_TARGET_DIR
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
target="${CARGO_TARGET_DIR:-$repo/target}"
out="$repo/bench/out/peers"
source "$repo/bench/venv.sh"
mkdir -p "$out"
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
cargo build --release --quiet -p tscal-core --features simd --example peers --manifest-path "$repo/Cargo.toml"
{
    "$venv/bin/python" -c 'import cv2, numpy, scipy; print(f"Peers: opencv {cv2.__version__}, numpy {numpy.__version__}, scipy {scipy.__version__}.")'
    echo
    "$venv/bin/python" "$repo/bench/peers/peers.py" "$out" "$target/release/examples/peers"
} | tee "$out/table.md"
python3 "$repo/bench/update_section.py" peers "$repo/BENCHMARKS.md" \
    --command "bash bench/peers/run.sh" --load-start "$load_start" < "$out/table.md"
bash "$repo/bench/run_calibration_vs_scipy.sh"
bash "$repo/bench/run_ntheo_vs_scipy.sh"
