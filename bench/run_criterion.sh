#!/usr/bin/env bash
# Runs the criterion benches of one area and writes their table into BENCHMARKS.md (section
# `core` or `host`, by bench/criterion_table.py and bench/update_section.py).
#   core: cargo bench -p tscal-bench --bench camera --bench wahba --bench centroid
#   host: cargo bench -p tscal-bench --bench calibration --bench ntheo
# Usage: bash bench/run_criterion.sh core|host   (from anywhere; honours CARGO_TARGET_DIR)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
area="${1:-}"
case "$area" in
    core) groups=(camera wahba full_frame_1280x1024_u8 roi_64x64) ;;
    host) groups=(sensor_calibration_208_25 ntheo_bundle) ;;
    *) echo "usage: bash bench/run_criterion.sh core|host" >&2; exit 2 ;;
esac
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
start="$(date +%s)"
if [[ "$area" == core ]]; then
    cargo bench -q -p tscal-bench --bench camera --bench wahba --bench centroid
else
    cargo bench -q -p tscal-bench --bench calibration
    cargo bench -q -p tscal-bench --bench ntheo
fi
python3 bench/criterion_table.py "$target/criterion" "${groups[@]}" --since "$start" \
    | python3 bench/update_section.py "$area" BENCHMARKS.md \
        --command "bash bench/run_criterion.sh $area" --load-start "$load_start"
