#!/usr/bin/env bash
# From a recording to a written calibration, timed: a 261-position MCAP recording (the paper's
# simulated bench, seed 1) whose spots are 64 × 64 8-bit raw windows is calibrated by
# `tscal calibrate sensor REC.mcap --out CAL.json`, which reads the file, decodes every window,
# centroids it with the firmware's code, calibrates and writes the file. The process time (user +
# system CPU of the tscal process, from the kernel's rusage) of 15 runs, written into
# BENCHMARKS.md (section `windows-to-calibration`). Target: ≤ 50 ms.
#
#   bash bench/run_windows_to_calibration.sh   (from anywhere; honours CARGO_TARGET_DIR)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
out="$target/bench-windows"
mkdir -p "$out"
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
cargo build --release -q -p tscal
cargo run --release -q -p tscal-acquire --features simulated --example window_recording -- \
    "$out/windows.mcap" > /dev/null
python3 - "$target/release/tscal" "$out" <<'PY' | tee "$out/table.md"
import os, resource, statistics, subprocess, sys
tscal, out = sys.argv[1], sys.argv[2]
rec, cal = os.path.join(out, "windows.mcap"), os.path.join(out, "cal.json")
times = []
for _ in range(15):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([tscal, "calibrate", "sensor", rec, "--out", cal], check=True,
                   stdout=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    times.append((after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime) * 1e3)
median = statistics.median(times)
size = os.path.getsize(rec)
verdict = "met" if median <= 50 else "not met"
print("| bench | median | min–max (15 runs) | target |")
print("|---|---|---|---|")
print(f"| `tscal calibrate sensor` on a 261-position recording with 64 × 64 windows "
      f"({size / 1e6:.1f} MB), process time | {median:.1f} ms | {min(times):.1f}–{max(times):.1f} ms "
      f"| ≤ 50 ms: {verdict} |")
PY
python3 bench/update_section.py windows-to-calibration BENCHMARKS.md \
    --command "bash bench/run_windows_to_calibration.sh" --load-start "$load_start" < "$out/table.md"
