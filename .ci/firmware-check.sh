#!/usr/bin/env bash
# Builds the sensor firmware for the Cortex-M4F, runs it in an emulated board and reports its
# flash, static RAM and stack. See crates/firmware/README.md.
#
# Needs Debian's second Rust toolchain (rustc-web, cargo-web, rust-web-src: /usr/bin/rustc and
# /usr/bin/cargo, 1.96, with the standard library's source), lld and qemu-system-arm; installs them
# with apt-get when missing. The host workspace keeps using rustup's toolchain.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
firmware="$repo/crates/firmware"
target_dir="$firmware/target"
elf="$target_dir/thumbv7em-none-eabihf/release/tscal-firmware"
out_dir="$target_dir/check"
qemu_timeout_s=120
started_s=$(date +%s)

log() { printf 'firmware-check: %s\n' "$*" >&2; }

# --- 1. toolchain -------------------------------------------------------------------------------
packages=(rustc-web cargo-web rust-web-src lld qemu-system-arm)
have_toolchain() {
    [[ -x /usr/bin/rustc && -x /usr/bin/cargo && -d /usr/lib/rustlib/src/rust/library/core ]] &&
        command -v ld.lld >/dev/null && command -v qemu-system-arm >/dev/null
}
if ! have_toolchain; then
    log "installing ${packages[*]}"
    sudo_cmd=()
    [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
    export DEBIAN_FRONTEND=noninteractive
    "${sudo_cmd[@]}" apt-get update
    "${sudo_cmd[@]}" apt-get install -y --no-install-recommends "${packages[@]}"
    have_toolchain || { log "toolchain still incomplete after apt-get"; exit 1; }
fi
log "$(/usr/bin/rustc -V); $(qemu-system-arm --version | head -n1)"

# --- 2. build -----------------------------------------------------------------------------------
log "building the image"
(
    cd "$firmware"
    # Debian's rustc, not rustup's proxy; RUSTC_BOOTSTRAP unlocks -Zbuild-std on a stable compiler.
    RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 CARGO_TARGET_DIR="$target_dir" \
        /usr/bin/cargo build --release --locked
)

# --- 3. run -------------------------------------------------------------------------------------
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
cat "$out_dir/stdout.txt"
if [[ $status -eq 124 ]]; then
    log "FAIL: the image did not exit within ${qemu_timeout_s} s"
    exit 1
elif [[ $status -ne 0 ]]; then
    log "FAIL: the image exited with status $status"
    exit 1
fi

log "passed in $(($(date +%s) - started_s)) s"
