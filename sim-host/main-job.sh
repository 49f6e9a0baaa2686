#!/usr/bin/env bash
# The main job with defaults (README): `microvalue demo`, which collects data in the rapier
# Panda simulation, trains the World Value Functions (offline DQN, discrete BCQ) and the
# Diffusion Value Function, evaluates every controller on reach and the regions4 tasks on
# seeds never used for collection or training, and writes OUT_DIR/report.md, report.json and
# success.png and costs.png. A killed run resumes where it stopped when started again with the same OUT_DIR.
#   bash sim-host/main-job.sh [OUT_DIR] [--quick]      (default OUT_DIR: out)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out}
shift || true
# The job runs every blob as Cortex-M4 firmware in qemu: the thumb target and qemu first. The
# demo builds the serial firmware once and loads each blob into its flash region at qemu's start.
bash runtime/firmware/install-toolchain.sh
cargo build --release -p microvalue-cli --bin microvalue
"${CARGO_TARGET_DIR:-target}/release/microvalue" demo --out "$out" "$@"
