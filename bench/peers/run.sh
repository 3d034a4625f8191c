#!/usr/bin/env bash
# Side-by-side benchmarks of tscal against the tools a metrology engineer would otherwise use
# (OpenCV, NumPy, SciPy), on the same inputs, in one run. Prints Markdown tables; paste them into
# BENCHMARKS.md with the date and the machine.
#
#   bash bench/peers/run.sh            # creates bench/.venv on first use
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
venv="$repo/bench/.venv"
out="$repo/bench/out/peers"
if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy scipy opencv-python-headless
fi
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(date -u +%F)"
"$venv/bin/python" -c 'import cv2, numpy, scipy; print(f"peers: opencv {cv2.__version__}, numpy {numpy.__version__}, scipy {scipy.__version__}")'
cargo build --release --quiet -p tscal-core --features simd --example peers --manifest-path "$repo/Cargo.toml"
"$venv/bin/python" "$repo/bench/peers/peers.py" "$out" "$repo/target/release/examples/peers"
# The calibration and N-theodolite rows have their own scripts beside this one.
for extra in "$repo"/bench/run_calibration_vs_scipy.sh "$repo"/bench/run_ntheo_vs_scipy.sh; do
    if [[ -f "$extra" ]]; then bash "$extra"; fi
done
