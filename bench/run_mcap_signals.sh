#!/usr/bin/env bash
# Stops `tscal acquire --simulated` with each stop signal (SIGINT, SIGTERM, SIGHUP) once the
# first positions are recorded, checks the exit code (130, 143, 129), and opens every recording
# with the official MCAP reader (the `mcap` package from PyPI, installed into bench/.venv on
# first use), which reads the summary and footer and checks every chunk's CRC.
# Usage: bash bench/run_mcap_signals.sh   (from anywhere; honours CARGO_TARGET_DIR)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
target="${CARGO_TARGET_DIR:-$repo/target}"
out="$target/mcap-signals"
rm -rf "$out"
mkdir -p "$out"
cargo build -q -p tscal
tscal="$target/debug/tscal"
source "$repo/bench/venv.sh"
"$venv/bin/python" -c "import mcap" 2> /dev/null || "$venv/bin/pip" install --quiet mcap
status=0
files=()
for signal in INT TERM HUP; do
    file="$out/$signal.mcap"
    "$tscal" acquire --simulated --seed 3 --out "$file" > /dev/null 2> "$out/$signal.stderr" &
    pid=$!
    # Once the first positions are in the file.
    until [ -f "$file" ] && [ "$(stat -c %s "$file")" -gt 40000 ]; do sleep 0.01; done
    kill "-$signal" "$pid"
    code=0
    wait "$pid" || code=$?
    case $signal in INT) want=130 ;; TERM) want=143 ;; HUP) want=129 ;; esac
    echo "SIG$signal: exit $code (expected $want); $(tail -1 "$out/$signal.stderr")"
    [ "$code" -eq "$want" ] || status=1
    files+=("$file")
done
"$venv/bin/python" bench/mcap_official_reader.py "${files[@]}" || status=1
exit "$status"
