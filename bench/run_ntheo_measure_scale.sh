#!/usr/bin/env bash
# `tscal ntheo measure` at scale (docs/ntheo.md, "Figures", item 5): 10^5 points uniform in [W]'s
# measuring volume with a length between each consecutive pair, measured with a two-station
# system whose stations carry their CMM covariance; wall time and peak memory by /usr/bin/time -v.
#
# Usage: bash bench/run_ntheo_measure_scale.sh [POINTS]   (default 100000; honours CARGO_TARGET_DIR)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
points="${1:-100000}"
out="$target/bench-ntheo-measure"
mkdir -p "$out"
cargo build --release -q -p tscal
tscal="$target/release/tscal"
"$tscal" simulate ntheo --seed 1 --out-dir "$out" --measure-points "$points" > /dev/null
for s in left right; do
    "$tscal" ntheo intrinsics "$out/cmm-$s.json" --out "$out/$s-cmm.json" > /dev/null
done
"$tscal" ntheo calibrate "$out/calibration-aims.json" --stations "$out/left-cmm.json" \
    "$out/right-cmm.json" --out "$out/system.json" > /dev/null
/usr/bin/time -v "$tscal" ntheo measure "$out/measure-aims.json" --system "$out/system.json" \
    --json > "$out/measured.json" 2> "$out/time.txt"
echo "$points points, $((points / 2)) lengths:"
grep -E "Elapsed \(wall clock\)|Maximum resident set size" "$out/time.txt"
