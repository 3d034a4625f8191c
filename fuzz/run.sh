#!/usr/bin/env bash
# Runs the fuzz targets and minimises their corpora (see README.md).
#
#   fuzz/run.sh [TARGET] [RUNS]     TARGET: one of `cargo fuzz list` (default: all, in turn)
#                                   RUNS:   executions per target (default: 10 000 000)
#
# Installs cargo-fuzz if missing; builds with the installed stable toolchain through
# RUSTC_BOOTSTRAP=1 and `-s none` (no sanitizer runtime), or, if that fails, with Debian's
# second toolchain (rustc-web / cargo-web at /usr/bin, as the firmware build uses).
# Logs and a summary line per target go to $FUZZ_LOG_DIR (default: fuzz/target/logs).
# Exit status: 0 when every target ran RUNS executions without a crash, 1 otherwise.
set -uo pipefail

cd "$(dirname "$0")"
target_filter=${1:-}
runs=${2:-10000000}
log_dir=${FUZZ_LOG_DIR:-target/logs}
mkdir -p "$log_dir"

if ! command -v cargo-fuzz > /dev/null; then
    cargo install cargo-fuzz --locked || exit 1
fi
export RUSTC_BOOTSTRAP=1
if ! cargo fuzz build -s none > "$log_dir/build.log" 2>&1; then
    echo "stable toolchain with RUSTC_BOOTSTRAP=1 failed (see $log_dir/build.log); trying Debian's" >&2
    if [ ! -x /usr/bin/cargo ] || [ ! -x /usr/bin/rustc ]; then
        apt-get install -y rustc-web cargo-web || exit 1
    fi
    export PATH=/usr/bin:$PATH RUSTC=/usr/bin/rustc
    cargo fuzz build -s none > "$log_dir/build.log" 2>&1 || {
        echo "build failed with both toolchains, see $log_dir/build.log" >&2
        exit 1
    }
fi

if [ -n "$target_filter" ]; then
    targets=("$target_filter")
else
    mapfile -t targets < <(cargo fuzz list)
fi

flags=(-runs="$runs" -timeout=1 -rss_limit_mb=1024 -malloc_limit_mb=1024 -print_final_stats=1)
summary="$log_dir/summary.tsv"
[ -f "$summary" ] || printf 'date\ttarget\truns\texecuted\texec_per_s\twall_s\tpeak_rss_mb\tfailures\tcorpus_files\tcorpus_bytes\n' > "$summary"
status=0
for target in "${targets[@]}"; do
    corpus=corpus/$target
    mkdir -p "$corpus"
    log=$log_dir/$target.log
    marker=$log_dir/$target.started
    touch "$marker"
    started=$(date +%s)
    cargo fuzz run -s none "$target" "$corpus" -- "${flags[@]}" > "$log" 2>&1
    rc=$?
    wall=$(($(date +%s) - started))
    # crash-, timeout-, oom- and slow-unit- files written by this run.
    failures=$(find "artifacts/$target" -type f -newer "$marker" 2> /dev/null | wc -l)
    if [ "$rc" -ne 0 ]; then
        status=1
        echo "$target: exit $rc, see $log and artifacts/$target" >&2
    fi
    # Minimised on edge coverage alone (`-use_counters=0`): the same edges in a fraction of the
    # files that hit-count buckets would keep, small enough to commit and to run in the tests.
    cargo fuzz cmin -s none "$target" "$corpus" -- -use_counters=0 \
        > "$log_dir/$target.cmin.log" 2>&1 || status=1
    stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
    files=$(find "$corpus" -type f | wc -l)
    bytes=$(find "$corpus" -type f -printf '%s\n' | awk '{s += $1} END {print s + 0}')
    line=$(printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s' "$(date -u +%FT%TZ)" "$target" "$runs" \
        "$(stat number_of_executed_units)" "$(stat average_exec_per_sec)" "$wall" \
        "$(stat peak_rss_mb)" "$failures" "$files" "$bytes")
    echo "$line" >> "$summary"
    echo "$line"
done
exit "$status"
