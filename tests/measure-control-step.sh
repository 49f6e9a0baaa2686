#!/usr/bin/env bash
# Host time per control step of the runtime's controllers, and per pass of the WVF's q network
# alone, every dense mode (criterion: tests/benches/control_step.rs), written to
# docs/measurements/host-control-step.md.
# Usage: bash tests/measure-control-step.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/measurements/host-control-step.md
load=$(cut -d' ' -f1-3 /proc/loadavg)
cpu=$(awk -F': ' '/^model name/ { print $2; exit }' /proc/cpuinfo)
# bencher format: `test <name> ... bench: <ns> ns/iter (+/- <ns>)`.
results=$(cargo bench -q -p microvalue-tests --bench control_step -- --output-format bencher 2>/dev/null |
  sed -n 's/^test \(.*\) \.\.\. bench: *\([0-9,]*\) ns\/iter (+\/- \([0-9,]*\))$/\1|\2|\3/p' |
  tr -d , | awk -F'|' '{ printf "| %s | %.1f | %.1f |\n", $1, $2 / 1000, $3 / 1000 }')
[[ -n $results ]] || { echo "no benchmark results" >&2; exit 1; }
tmp=$(mktemp "docs/measurements/.host-control-step.md.XXXXXX")
trap 'rm -f "$tmp"' EXIT
{
  echo 'Written by `bash tests/measure-control-step.sh`.'
  echo
  echo "Time per control step of the runtime's controllers, and per pass of the WVF's q network alone,"
  echo "on the host, release build, one thread"
  echo "(criterion's typical time and spread as its bencher output prints them; networks random at the trainer's default sizes, see"
  echo "tests/benches/control_step.rs). $cpu; load average $load when it started."
  echo
  echo "| benchmark / mode | µs per step (per pass for q) | +/- µs |"
  echo "|---|---:|---:|"
  printf '%s\n' "$results"
  echo
  echo "Toolchain: $(rustc -V)."
} > "$tmp"
chmod 644 "$tmp"
mv "$tmp" "$out"
cat "$out"
