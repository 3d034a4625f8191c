#!/usr/bin/env python3
"""Replace one generated section of a Markdown file with the block read from stdin.

Usage: update_section.py SECTION FILE --command CMD [--load-start "L1 L5 L15"] [--dry-run]

The section is everything between the lines `<!-- BEGIN SECTION -->` and `<!-- END SECTION -->`
(each must occur exactly once, BEGIN first). The block on stdin is written there with a `run`
column added to every table in it (each row then names its run, `A`) and, below it, the run's
list item: the command, the date (UTC), the machine (`nproc` cores and the CPU model of
/proc/cpuinfo), the load average (at the start, if given, and now) and the commit of FILE's
checkout (`+ uncommitted changes` when tracked files other than FILE differ from it). Every bench script
calls this, so none of them formats the provenance itself.

--dry-run prints the new file to stdout instead of writing FILE.
"""

import argparse
import datetime
import os
import re
import subprocess
import sys
from pathlib import Path

SEPARATOR = re.compile(r"^\|(\s*:?-+:?\s*\|)+\s*$")


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "CPU model unknown"


def load_average():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def commit_of(path):
    """The commit of `path`'s checkout; changes to `path` itself (the sections written by the
    other bench scripts) do not count as uncommitted changes."""

    def git(*args):
        return subprocess.run(["git", "-C", str(path.parent), *args], capture_output=True, text=True)

    head = git("rev-parse", "--short", "HEAD")
    if head.returncode != 0:
        return "commit unknown (not a git checkout)"
    dirty = git("status", "--porcelain", "--untracked-files=no", "--", ":(top)",
                f":(exclude){path.name}").stdout.strip()
    return f"commit {head.stdout.strip()}" + (" + uncommitted changes" if dirty else "")


def provenance(command, load_start, path):
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    cores = len(os.sched_getaffinity(0))  # what `nproc` prints
    load = load_average()
    load = f"{load_start} → {load}" if load_start else load
    return f"`{command}` · {date} · {cores} cores, {cpu_model()} · load {load} · {commit_of(path)}"


def with_run_column(block, run):
    """Adds a last column `run` to every Markdown table of `block`, naming `run` in each row."""
    out, in_table = [], False
    for line in block.splitlines():
        stripped = line.rstrip()
        if stripped.startswith("|") and stripped.endswith("|"):
            if not in_table:
                stripped += " run |"
            elif SEPARATOR.match(stripped):
                stripped += "---|"
            else:
                stripped += f" {run} |"
            in_table = True
        else:
            in_table = False
        out.append(stripped)
    return out


def splice(text, section, new_lines, path):
    """`text` with the lines strictly between the section's markers replaced by `new_lines`."""
    lines = text.splitlines()
    begin, end = f"<!-- BEGIN {section} -->", f"<!-- END {section} -->"
    begins = [i for i, line in enumerate(lines) if line.strip() == begin]
    ends = [i for i, line in enumerate(lines) if line.strip() == end]
    if len(begins) != 1 or len(ends) != 1:
        raise SystemExit(f"{path}: expected one `{begin}` and one `{end}`, found "
                         f"{len(begins)} (lines {[i + 1 for i in begins]}) and "
                         f"{len(ends)} (lines {[i + 1 for i in ends]})")
    if ends[0] < begins[0]:
        raise SystemExit(f"{path}: `{end}` (line {ends[0] + 1}) comes before `{begin}` "
                         f"(line {begins[0] + 1})")
    return "\n".join(lines[: begins[0] + 1] + new_lines + lines[ends[0]:]) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("section")
    parser.add_argument("file", type=Path)
    parser.add_argument("--command", required=True, help="the command that produced the block")
    parser.add_argument("--load-start", help="load average at the start of the run")
    parser.add_argument("--dry-run", action="store_true")
    args = parser.parse_args()

    block = sys.stdin.read().strip("\n")
    if not block:
        raise SystemExit("update_section.py: empty block on stdin, section left as it was")
    new_lines = with_run_column(block, "A") + [
        "",
        f"- Run A: {provenance(args.command, args.load_start, args.file.resolve())}.",
    ]
    text = splice(args.file.read_text(), args.section, new_lines, args.file)
    if args.dry_run:
        sys.stdout.write(text)
    else:
        args.file.write_text(text)
        print(f"{args.file}: section `{args.section}` updated", file=sys.stderr)


if __name__ == "__main__":
    main()
