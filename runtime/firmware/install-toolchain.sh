#!/usr/bin/env bash
# What building and running the firmware needs, installed where missing: the bare-metal Rust
# targets (Cortex-M4F for the firmware, Cortex-M0 for the runtime's smallest build), llvm-tools
# (size reports), clippy (the test command's lints), qemu-system-arm and cmake (Debian's
# apt-get, as root; cmake builds the HDF5 C library that `microvalue import minari` links,
# from source). The test command, the main job and the measure scripts call it, so each works
# on a fresh machine.
#   bash runtime/firmware/install-toolchain.sh
set -euo pipefail
# Lists are read whole before matching: `grep -q` on a pipe can stop its writer early.
targets=$(rustup target list --installed)
for target in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  grep -qx "$target" <<<"$targets" || rustup target add "$target"
done
components=$(rustup component list --installed)
for component in llvm-tools clippy; do
  grep -q "^$component" <<<"$components" || rustup component add "$component"
done
missing=()
command -v qemu-system-arm >/dev/null 2>&1 || missing+=(qemu-system-arm)
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
if ((${#missing[@]})); then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi
