#!/usr/bin/env python3
"""A Markdown table of criterion's latest figures for the named benchmark groups.

Usage: criterion_table.py CRITERION_DIR GROUP... [--since EPOCH_SECONDS]

Reads CRITERION_DIR/<group>/<function>/new/estimates.json (criterion's median and its 95 %
confidence interval, in ns per iteration) and, beside it, benchmark.json (the bench's id and
throughput: a bench that times N elements per iteration also gets a per-element figure). Rows
come in the order of the groups given, then by function name. With --since, estimates written
before that time (left over from an earlier run) are skipped and named on stderr. Prints the
table on stdout for bench/update_section.py; exits 1 if no estimate qualifies.
"""

import argparse
import json
import sys
from pathlib import Path

# Targets by bench id: an upper bound on the median per element (or per iteration), in ns.
UPPER_BOUND_NS = {
    "camera/unproject_paper": 50.0,
    "wahba/closed_form": 100.0,
    "sensor_calibration_208_25/least_squares": 1e6,
}
# Targets as a speed ratio: (bench, faster bench, minimum ratio of their medians).
RATIOS = [("wahba/svd", "wahba/closed_form", 5.0)]


def human(ns):
    for unit, scale in (("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.4g} {unit}"
    return f"{ns:.4g} ns"


def estimates_under(criterion_dir, group, since):
    """(bench id, median ns, CI low ns, CI high ns, elements per iteration) of one group."""
    rows = []
    for path in sorted((criterion_dir / group).glob("**/new/estimates.json")):
        if since is not None and path.stat().st_mtime < since:
            print(f"criterion_table.py: {path} predates this run, skipped", file=sys.stderr)
            continue
        new = path.parent
        meta_path = new / "benchmark.json"
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        bench_id = meta.get("full_id") or new.parent.relative_to(criterion_dir).as_posix()
        elements = (meta.get("throughput") or {}).get("Elements")
        median = json.loads(path.read_text())["median"]
        ci = median["confidence_interval"]
        rows.append((bench_id, median["point_estimate"], ci["lower_bound"], ci["upper_bound"], elements))
    return rows


def target_cell(bench_id, per_item_ns, medians):
    if bench_id in UPPER_BOUND_NS:
        bound = UPPER_BOUND_NS[bench_id]
        return f"≤ {human(bound)}: " + ("met" if per_item_ns <= bound else "**MISSED**")
    for slow, fast, minimum in RATIOS:
        if bench_id == slow and fast in medians:
            ratio = medians[slow] / medians[fast]
            return f"{fast} {ratio:.1f}× faster (≥ {minimum:g}×): " + ("met" if ratio >= minimum else "**MISSED**")
    return ""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("criterion_dir", type=Path)
    parser.add_argument("groups", nargs="+")
    parser.add_argument("--since", type=float, help="skip estimates older than this (epoch seconds)")
    args = parser.parse_args()

    rows = [r for group in args.groups for r in estimates_under(args.criterion_dir, group, args.since)]
    if not rows:
        raise SystemExit(f"criterion_table.py: no estimates for {' '.join(args.groups)} "
                         f"under {args.criterion_dir}")
    medians = {r[0]: r[1] for r in rows}
    print("| bench | median | 95 % CI | per element | target |")
    print("|---|---|---|---|---|")
    for bench_id, median, low, high, elements in rows:
        per_item = median / elements if elements and elements > 1 else median
        per_cell = f"{human(per_item)} ({elements} elements)" if elements and elements > 1 else ""
        print(f"| `{bench_id}` | {human(median)} | {human(low)}–{human(high)} | {per_cell} | "
              f"{target_cell(bench_id, per_item, medians)} |")


if __name__ == "__main__":
    main()
