#!/usr/bin/env bash
# The main job with defaults, as far as the pipeline exists today: collect data in
# the rapier Panda simulation, train World Value Functions offline (offline DQN and
# discrete BCQ) and the Diffusion Value Function, and evaluate them beside the oracle
# and the behaviour on seeds never used for collection or training. Export to int8
# blobs and the firmware-in-the-loop report come with `microvalue demo` (issues 6, 7).
#   bash sim-host/main-job.sh [OUT_DIR]      (default OUT_DIR: out)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out}
mkdir -p "$out"
cargo build --release -p microvalue-sim
mv="${CARGO_TARGET_DIR:-target}/release/microvalue"

"$mv" collect --scenario reach --policy noisy --episodes 4000 --seed 1 --out "$out/reach.mvd"
for algo in dqn bcq; do
  "$mv" train wvf --algo "$algo" --data "$out/reach.mvd" --out "$out/wvf-$algo" --steps 10000 --seed 1
done
"$mv" train dvf --data "$out/reach.mvd" --out "$out/dvf" --steps 4000

report="$out/report.md"
{
  echo "# microvalue main job: reach"
  echo
  echo "Data: 4000 noisy episodes, seed 1. Evaluation: 500 episodes from seed 1000003."
  echo
  echo '```'
  for controller in oracle noisy; do
    "$mv" eval --controller "$controller" --scenario reach --episodes 500 --seed 1000003
    echo
  done
  for algo in dqn bcq; do
    "$mv" eval --checkpoint "$out/wvf-$algo" --scenario reach --episodes 500 --seed 1000003
    echo
  done
  "$mv" dvf eval --checkpoint "$out/dvf" --data "$out/reach.mvd" --episodes 500
  echo '```'
} | tee "$report"
echo "report written to $report"
