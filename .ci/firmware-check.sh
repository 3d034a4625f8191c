#!/usr/bin/env bash
# Builds the sensor firmware for the Cortex-M4F, runs it in an emulated board and reports its
# flash, static RAM and stack, then checks every link frame it sent against the host build of
# tscal-core on the same inputs (tests/tests/firmware/). See crates/firmware/README.md.
#
# Budgets: flash <= 64 KiB for the code (the compiled-in test session excluded), static RAM +
# stack <= 16 KiB. Over budget fails the check. For local experiments only,
# FIRMWARE_IGNORE_BUDGET=1 reports an overrun as OVER TARGET and passes anyway.
#
# Needs Debian's second Rust toolchain (rustc-web, cargo-web, rust-web-src: /usr/bin/rustc and
# /usr/bin/cargo, 1.96, with the standard library's source), lld and qemu-system-arm;
# .ci/firmware-toolchain.sh installs them with apt-get when missing, .ci/firmware-build.sh builds. The host workspace keeps using
# rustup's toolchain.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
firmware="$repo/crates/firmware"
target_dir="$firmware/target"
elf="$target_dir/thumbv7em-none-eabihf/release/tscal-firmware"
out_dir="$target_dir/check"
session="$firmware/inputs/session.bin"
flash_budget_bytes=65536
ram_budget_bytes=16384
qemu_timeout_s=120
started_s=$(date +%s)

log() { printf 'firmware-check: %s\n' "$*" >&2; }

# --- 1.–2. toolchain and build ----------------------------------------------------------------
log "building the image"
bash "$repo/.ci/firmware-build.sh"
log "$(/usr/bin/rustc -V); $(qemu-system-arm --version | head -n1)"

# --- 3. sizes ----------------------------------------------------------------------------------
# Flash holds the vector table, code, read-only data and the initial values of .data; static RAM is
# .data, .bss and .uninit (everything the linker places at 0x2000_0000 and up).
read -r flash_bytes static_ram_bytes < <(size -A "$elf" | awk '
    $1 ~ /^\./ && $1 !~ /^\.(debug|comment|ARM|symtab|strtab|shstrtab)/ {
        if ($3 >= 536870912) { ram += $2; if ($1 == ".data") flash += $2 } else { flash += $2 }
    }
    END { print flash + 0, ram + 0 }')
session_bytes=$(stat -c %s "$session")
code_flash_bytes=$((flash_bytes - session_bytes))

# --- 4. run -------------------------------------------------------------------------------------
mkdir -p "$out_dir"
log "running the image under qemu (timeout ${qemu_timeout_s} s)"
set +e
(
    # Semihosting file operations are relative to qemu's working directory.
    cd "$out_dir"
    timeout "$qemu_timeout_s" qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
        -semihosting-config enable=on,target=native -kernel "$elf"
) >"$out_dir/stdout.txt"
status=$?
set -e
grep -v '^frame ' "$out_dir/stdout.txt" | grep -v '^record ' || true
if [[ $status -eq 124 ]]; then
    log "FAIL: the image did not exit within ${qemu_timeout_s} s"
    exit 1
elif [[ $status -ne 0 ]]; then
    log "FAIL: the image exited with status $status"
    exit 1
fi

stack_bytes=$(awk '$1 == "stack-high-water-bytes" { print $2 }' "$out_dir/stdout.txt")
[[ -n "$stack_bytes" ]] || { log "FAIL: the image reported no stack high-water mark"; exit 1; }
ram_bytes=$((static_ram_bytes + stack_bytes))

# --- 5. compare with the host ----------------------------------------------------------------
log "checking the frames against the host build of tscal-core"
(
    cd "$repo"
    # `--workspace` keeps the features of `cargo test --workspace`, so the test binary CI has just
    # built is reused (with `-p tscal-e2e` alone, feature unification differs and every
    # dependency builds again).
    TSCAL_FIRMWARE_OUTPUT="$out_dir/stdout.txt" cargo test --workspace --test firmware -- \
        --ignored --exact firmware_answers_like_the_host_core --nocapture
)

# --- 6. report ----------------------------------------------------------------------------------
verdict() { if (($1 <= $2)); then echo "within target"; else echo "OVER TARGET"; fi; }
log "flash: ${flash_bytes} B total = ${code_flash_bytes} B code and constants + ${session_bytes} B test session; target ${flash_budget_bytes} B for the code: $(verdict "$code_flash_bytes" "$flash_budget_bytes")"
log "RAM: ${static_ram_bytes} B static + ${stack_bytes} B stack (painted high-water mark) = ${ram_bytes} B; target ${ram_budget_bytes} B: $(verdict "$ram_bytes" "$ram_budget_bytes")"
over=0
((code_flash_bytes <= flash_budget_bytes)) || over=1
((ram_bytes <= ram_budget_bytes)) || over=1
if ((over)); then
    if [[ "${FIRMWARE_IGNORE_BUDGET:-0}" == 1 ]]; then
        log "over budget; not failing because FIRMWARE_IGNORE_BUDGET=1"
    else
        log "FAIL: over budget"
        exit 1
    fi
fi
log "passed in $(($(date +%s) - started_s)) s"
