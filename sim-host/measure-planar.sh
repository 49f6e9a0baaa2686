#!/usr/bin/env bash
# The planar puck task end to end, the path any robot's logged data takes: collect noisy
# transitions (at most 100,000), write them as a D4RL-style .npz and import that back, train
# WVF discrete BCQ and the DVF on the import, export each as f32 and w8a8, evaluate every blob
# on 500 episodes of seeds the data never used (in process), and the w8a8 blobs again as
# Cortex-M4 firmware in qemu over the serial link. Writes docs/measurements/planar.md. A killed
# run started again resumes its training (`--resume`).
#
#   bash sim-host/measure-planar.sh [WORK_DIR]     (default target/planar)
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-target/planar}"
mkdir -p "$work"
cargo build --release -p microvalue-cli
mv=target/release/microvalue
episodes=500
pil_episodes=100

"$mv" planar collect --episodes 3000 --seed 0 --noise 0.3 \
  --out "$work/collected.mvd" --npz "$work/planar.npz" | tee "$work/collect.txt"
"$mv" import npz "$work/planar.npz" --out "$work/planar.mvd" --success-distance 0.05 \
  --goal-in-observation 0,1 --action-table grid:3 --goal-range=-0.4,-0.4:0.4,0.4 \
  --scenario planar --behaviour noisy-heading | tee "$work/import.txt"

"$mv" train wvf --algo bcq --data "$work/planar.mvd" --out "$work/wvf-bcq" --resume --quiet
"$mv" train dvf --data "$work/planar.mvd" --out "$work/dvf" --resume --quiet

rows=()
for model in wvf-bcq dvf; do
  for mode in f32 w8a8; do
    blob="$work/$model-$mode.mvb"
    "$mv" export --checkpoint "$work/$model" --mode "$mode" --calibration "$work/planar.mvd" \
      --out "$blob" > "$work/$model-$mode-export.txt"
    "$mv" planar eval --model "$blob" --episodes "$episodes" --json > "$work/$model-$mode.json"
    rows+=("$model $mode in-process $work/$model-$mode.json")
    if [[ $mode == w8a8 ]]; then
      "$mv" planar eval --model "$blob" --episodes "$pil_episodes" --pil --json \
        > "$work/$model-$mode-pil.json"
      rows+=("$model $mode qemu $work/$model-$mode-pil.json")
    fi
  done
done

out=docs/measurements/planar.md
{
  echo "# The planar puck task, from imported data to firmware"
  echo
  echo 'Written by `bash sim-host/measure-planar.sh` (the task: `sim-host/src/planar.rs`).'
  echo
  echo "Data: $(sed 's/: [^:]*$//' "$work/collect.txt")."
  echo
  echo "Import of its .npz: $(sed -n 2p "$work/import.txt")."
  echo
  echo "Each blob on $episodes episodes in process and $pil_episodes as Cortex-M4 firmware in qemu,"
  echo "seeds from 1000003 (collection used seed 0):"
  echo
  echo "| model | blob | where | success | 95% interval | actions per episode | instructions per step |"
  echo "|---|---|---|---:|---|---:|---:|"
  for row in "${rows[@]}"; do
    read -r model mode where file <<<"$row"
    python3 - "$model" "$mode" "$where" "$file" <<'PY'
import json, sys
model, mode, where, path = sys.argv[1:]
r = json.load(open(path))
lo, hi = r["success_interval_95"]
ins = r["mean_instructions"]
ins = f"{ins:,.0f}" if ins is not None else ""
print(f"| {model} | {mode} | {where} | {100*r['success_rate']:.1f}% | {100*lo:.1f}-{100*hi:.1f}% "
      f"| {r['mean_length']:.1f} | {ins} |")
PY
  done
} > "$out.tmp"
mv "$out.tmp" "$out"
cat "$out"
