#!/usr/bin/env bash
# The one test command (README): installs what it needs, then runs every test,
# the bare-metal builds and the firmware checks.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== toolchain"
rustup target add thumbv7em-none-eabihf thumbv6m-none-eabi
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-system-arm
fi

echo "== runtime on bare metal"
cargo build -p microvalue-runtime --target thumbv7em-none-eabihf
cargo build -p microvalue-runtime --target thumbv6m-none-eabi

echo "== workspace tests"
cargo test --workspace
