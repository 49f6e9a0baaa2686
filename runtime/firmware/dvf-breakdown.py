#!/usr/bin/env python3
"""A DVF control step on the Cortex-M4 broken down: its denoiser pass op by op, then the step
into its network passes and the rest, and what the same networks cost at another N and K.

    python3 dvf-breakdown.py OPS INSPECT_JSON STEP [--samples N --steps K ...]

OPS is the `ops` firmware's output on the blob (src/bin/ops.rs: each op's ticks over `repeat`
runs, each network's whole run), INSPECT_JSON `microvalue inspect --json` of the same blob (the
op labels and the controller's N, K and action count), STEP the mean instructions of one of
its control steps (the serial firmware's count, measure-controllers.sh's table). A tick is 40
instructions (qemu -icount shift=0).

A control step runs, per action of the table, the condition network once and N samples of K
denoiser passes (runtime/src/control/dvf.rs: `sample` reuses each action's condition and the
timestep network's outputs, which it runs once per sampler step), per behaviour goal. "The
rest" is the step less those passes: the DDIM arithmetic, the noise, the valuation and the
controller's bookkeeping.
"""
import argparse
import json
import sys

TICK = 40


def kind(label):
    """The group an op's label belongs to in the summary."""
    words = label.split()
    if words[0] == "dense":
        return f"dense {words[2]}"
    return {"mish": "activation (f32)", "silu": "activation (f32)", "tanh": "activation (f32)",
            "relu": "activation (f32)", "lookup": "activation (int8 table)",
            "layer-norm": "layer norm", "quantize": "quantize / dequantize",
            "dequantize": "quantize / dequantize"}.get(words[0], "add / copy / concat / embed")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("ops")
    p.add_argument("inspect")
    p.add_argument("step", type=float)
    p.add_argument("--samples", type=int, default=8, help="N of the projection")
    p.add_argument("--steps", type=int, default=4, help="K of the projection")
    p.add_argument("--budget", type=float, default=6.7e6, help="instructions per step")
    args = p.parse_args()

    repeat, ops, runs = 1, {}, {}
    for line in open(args.ops):
        f = line.split()
        if f and f[0] == "repeat":
            repeat = int(f[1])
        elif f and f[0] == "op":
            ops.setdefault(f[1], []).append(int(f[3]) * TICK / repeat)
        elif f and f[0] == "run":
            runs[f[1]] = int(f[2]) * TICK
    blob = json.load(open(args.inspect))
    controller = blob["controller"]
    if controller.get("kind") != "dvf":
        sys.exit(f"{args.inspect}: not a DVF blob")
    labels = {n["name"]: n["op_labels"] for n in blob["networks"]}
    condition, timestep, denoiser = controller["networks"]
    n, k = controller["samples"], len(blob["sampler_steps"])
    goals, actions = controller["behaviour_goals"], blob["actions"]

    costs = ops[denoiser]
    if len(costs) != len(labels[denoiser]):
        sys.exit(f"{len(costs)} op counts for {len(labels[denoiser])} ops of {denoiser}")
    total = sum(costs)
    print(f"denoiser pass op by op (instructions, decoding each op included; "
          f"sum {total:.0f}, whole run {runs[denoiser]}):")
    for index, (label, cost) in enumerate(zip(labels[denoiser], costs)):
        print(f"  {index:2d}  {label:24s} {cost:8.0f}  {100 * cost / total:5.1f}%")
    groups = {}
    for label, cost in zip(labels[denoiser], costs):
        groups[kind(label)] = groups.get(kind(label), 0.0) + cost
    print("  by kind:")
    for name, cost in sorted(groups.items(), key=lambda g: -g[1]):
        print(f"      {name:30s} {cost:8.0f}  {100 * cost / total:5.1f}%")

    def passes(n, k):
        return {denoiser: actions * goals * n * k, condition: actions * goals, timestep: k}

    used = passes(n, k)
    networks = sum(count * runs[name] for name, count in used.items())
    rest = args.step - networks
    print(f"control step at N = {n}, K = {k} ({actions} actions, {goals} behaviour goal(s)): "
          f"{args.step:.0f} instructions")
    for name, count in used.items():
        cost = count * runs[name]
        print(f"  {name:10s} {count:5d} passes x {runs[name]:6d} = {cost:9d}  "
              f"{100 * cost / args.step:5.1f}%")
    print(f"  the rest (DDIM arithmetic, noise, valuation, bookkeeping)    {rest:9.0f}  "
          f"{100 * rest / args.step:5.1f}%")
    per_sample_step = rest / (actions * goals * n * k)
    projected = passes(args.samples, args.steps)
    at = sum(count * runs[name] for name, count in projected.items())
    scaled = per_sample_step * actions * goals * args.samples * args.steps
    print(f"at N = {args.samples}, K = {args.steps}: network passes "
          f"{at:.0f}, with the rest scaled per denoiser pass {at + scaled:.0f} instructions; "
          f"budget {args.budget:.0f}: the denoiser pass would need to cost "
          f"{(args.budget - scaled - at + projected[denoiser] * runs[denoiser]) / projected[denoiser]:.0f} "
          f"instructions or less (it costs {runs[denoiser]})")


if __name__ == "__main__":
    main()
