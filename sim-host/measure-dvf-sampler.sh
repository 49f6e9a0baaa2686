#!/usr/bin/env bash
# The distilled one-step sampler beside the device DVF's two-step one, on regions4: collects the
# main job's regions4 data, trains the DVF in its Cortex-M4 shape (the teacher), distils it into
# a one-step denoiser (`--distill-k 1`) and into the device's two steps (`--distill-k 2`), then
# evaluates every model at the sampler settings below on all eight tasks, 500 episodes each,
# seeds never used for data; measures value accuracy against rollouts (`dvf measure`); and runs
# the one-step model at N = 8 and the device default as w8a8 Cortex-M4 firmware in qemu for
# their instructions per step. Writes docs/measurements/dvf-sampler.md. A killed run started
# again carries on: training resumes, finished evaluations are kept.
#
#   bash sim-host/measure-dvf-sampler.sh [WORK_DIR]     (default target/dvf-sampler)
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-target/dvf-sampler}"
mkdir -p "$work"
bash runtime/firmware/install-toolchain.sh
cargo build --release -p microvalue-cli --bin microvalue
mv="${CARGO_TARGET_DIR:-target}/release/microvalue"
data="$work/regions4.mvd"
episodes=500
pil_episodes=20
tasks='A,B,C,D,A|B,{A,B}&{B,C},!A,(A|B)&!C'

# The main job's data and training (sim-host/cli/src/commands/demo).
[[ -e $data ]] || "$mv" collect --scenario regions4 --policy noisy --episodes 4000 --seed 1 \
  --out "$data"
train() {
  local name=$1
  shift
  "$mv" train dvf --device --data "$data" --out "$work/$name" --steps 16000 --seed 1 \
    --resume --quiet "$@"
}
train teacher
train one-step --distill-steps 2000 --distill-k 1
train two-step --distill-steps 2000 --distill-k 2

# `evaluate MODEL N K`: success on every task, kept as JSON lines.
evaluate() {
  local file="$work/eval-$1-n$2-k$3.jsonl"
  [[ -e $file ]] && return
  "$mv" dvf eval --checkpoint "$work/$1" --data "$data" --n "$2" --k "$3" \
    --episodes "$episodes" --tasks "$tasks" --json > "$file.tmp"
  mv "$file.tmp" "$file"
}
settings=(
  "teacher 2 2"
  "teacher 4 2"
  "teacher 8 1"
  "teacher 8 4"
  "one-step 8 1"
  "one-step 2 1"
  "two-step 2 2"
)
for setting in "${settings[@]}"; do
  # shellcheck disable=SC2086 # the setting is three words
  evaluate $setting
done

for model in teacher one-step; do
  [[ -e $work/measure-$model/dvf-measure.md ]] ||
    "$mv" dvf measure --checkpoint "$work/$model" --data "$data" --out "$work/measure-$model" \
      > /dev/null
done

# The w8a8 blobs in the loop: the device default and the one-step model at N = 8.
pil() {
  local file="$work/pil-$1-n$2-k$3.json"
  [[ -e $file ]] && return
  local blob="$work/$1-n$2-k$3-w8a8.mvb"
  "$mv" export --checkpoint "$work/$1" --mode w8a8 --calibration "$data" --samples "$2" \
    --sampler-steps "$3" --out "$blob" > /dev/null
  "$mv" eval --scenario regions4 --model "$blob" --task B --episodes "$pil_episodes" \
    --seed 1000003 --pil --json > "$file.tmp"
  mv "$file.tmp" "$file"
}
pil teacher 2 2
pil one-step 8 1

out=docs/measurements/dvf-sampler.md
python3 - "$work" "$episodes" "$pil_episodes" "${settings[@]}" > "$out.tmp" <<'PY'
import json, sys

work, episodes, pil_episodes, *settings = sys.argv[1:]
labels = {
    "teacher": "trained",
    "one-step": "distilled for K = 1",
    "two-step": "distilled for K = 2",
}
print("# The distilled one-step sampler beside the device's two steps, on regions4")
print()
print("Written by `bash sim-host/measure-dvf-sampler.sh`.")
print()
print("Every model has the Cortex-M4 shape (hidden 24, one block) and one behaviour goal. The")
print("teacher trained 16,000 steps; each distilled model is the teacher plus 2,000 distillation")
print("steps. A control step runs 27 x N x K denoiser passes.")
print()
print(f"## Success, {episodes} episodes per task (seeds from 1000003)")
print()
rows = []
for setting in settings:
    model, n, k = setting.split()
    results = [json.loads(line) for line in open(f"{work}/eval-{model}-n{n}-k{k}.jsonl")]
    rows.append((model, int(n), int(k), results))
tasks = [r["task"] for r in rows[0][3]]
# A task's `|` would end its table cell.
cells = " | ".join("`" + t.replace("|", "\\|") + "`" for t in tasks)
print(f"| model | N | K | passes | {cells} | worst | mean |")
print("|---|---:|---:|---:|" + "---:|" * (len(tasks) + 2))
for model, n, k, results in rows:
    rates = [100 * r["success_rate"] for r in results]
    cells = " | ".join(f"{v:.1f}" for v in rates)
    worst, mean = min(rates), sum(rates) / len(rates)
    print(f"| {labels[model]} | {n} | {k} | {27 * n * k} | {cells} | {worst:.1f} | {mean:.1f} |")
print()
print("Success in percent; a 95% interval at 500 episodes is about 3 points wide either side near")
print("85%.")
print()
print("## Value accuracy against rollouts (`dvf measure`, N = 8)")
print()
print("| model | sampler | Spearman dense | rel. RMSE dense | Spearman sparse | rel. RMSE sparse |")
print("|---|---|---:|---:|---:|---:|")
for model in ["teacher", "one-step"]:
    for line in open(f"{work}/measure-{model}/dvf-measure.md"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0] in ("K=1", "K=2", "K=4") and cells[1] == "8":
            print(f"| {labels[model]} | {cells[0]} | " + " | ".join(cells[2:]) + " |")
print()
print(f"## As w8a8 Cortex-M4 firmware in qemu (task `B`, {pil_episodes} episodes)")
print()
print("| model | N | K | success | instructions per step |")
print("|---|---:|---:|---:|---:|")
for model, n, k in [("teacher", 2, 2), ("one-step", 8, 1)]:
    r = json.load(open(f"{work}/pil-{model}-n{n}-k{k}.json"))
    print(f"| {labels[model]} | {n} | {k} | {100 * r['success_rate']:.1f}% "
          f"| {r['pil']['mean_instructions']:,.0f} |")
PY
mv "$out.tmp" "$out"
cat "$out"
