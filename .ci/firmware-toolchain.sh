#!/usr/bin/env bash
# Installs what the firmware check needs, when it is missing: Debian's second Rust toolchain
# (rustc-web, cargo-web, rust-web-src: /usr/bin/rustc and /usr/bin/cargo with the standard
# library's source, for -Zbuild-std), lld and qemu-system-arm. Safe to run twice, and to run in
# the background while the host workspace builds (.ci/run does).
set -euo pipefail

log() { printf 'firmware-toolchain: %s\n' "$*" >&2; }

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
