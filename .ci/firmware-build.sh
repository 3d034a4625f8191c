#!/usr/bin/env bash
# Builds the sensor firmware image for the Cortex-M4F with Debian's toolchain (installing it
# first when missing, .ci/firmware-toolchain.sh) into crates/firmware/target. Safe to run twice:
# the second run finds the image fresh. .ci/run starts it in the background while the host
# workspace builds and tests; .ci/firmware-check.sh calls it again before running the image.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$repo/.ci/firmware-toolchain.sh"
cd "$repo/crates/firmware"
# Debian's rustc, not rustup's proxy; RUSTC_BOOTSTRAP unlocks -Zbuild-std on a stable compiler.
RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 CARGO_TARGET_DIR="$repo/crates/firmware/target" \
    /usr/bin/cargo build --release --locked
