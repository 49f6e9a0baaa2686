#!/usr/bin/env bash
# What building and running the firmware needs, installed where missing: the bare-metal Rust
# targets (Cortex-M4F for the firmware, Cortex-M0 for the runtime's smallest build), llvm-tools
# (size reports) and qemu-system-arm (Debian). The test command, the main job and the measure
# scripts call it, so each works on a fresh machine.
#   bash runtime/firmware/install-toolchain.sh
set -euo pipefail
installed=$(rustup target list --installed)
for target in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  grep -qx "$target" <<<"$installed" || rustup target add "$target"
done
rustup component list --installed | grep -q '^llvm-tools' || rustup component add llvm-tools
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-system-arm
fi
