#!/usr/bin/env bash
# Instructions per control step of the serial firmware running the default
# regions4 controllers on the emulated Cortex-M4 (qemu mps2-an386,
# -icount shift=0; the firmware's SysTick count of each step, 40
# instructions per tick), over whole regions4 episodes driven from the host
# (processor in the loop); with the blob bytes, the controller's scratch
# and the firmware's flash (.text + .rodata, which holds the blob).
# Blobs: random weights with the real shapes (tests/examples/controller_costs.rs).
# Prints the table and writes it to docs/measurements/firmware-controllers.md (atomically).
# Usage: bash runtime/firmware/measure-controllers.sh [EPISODES] (default 4)
set -euo pipefail
measurements="$(cd "$(dirname "$0")/../.." && pwd)/docs/measurements"
command="bash runtime/firmware/measure-controllers.sh${1:+ $1}"
cd "$(dirname "$0")"
bash install-toolchain.sh
episodes=${1:-4}
out=target/controllers
build=target/controllers-build
mkdir -p "$out"
costs() { (cd ../.. && cargo run -q --release -p microvalue-tests --example controller_costs -- "$@"); }
costs blobs "runtime/firmware/$out" > "$out/manifest.txt"

# The file gets the table as it is printed, line by line, then is renamed into place.
mkdir -p "$measurements"
tmp=$(mktemp "$measurements/.firmware-controllers.md.XXXXXX")
trap 'rm -f "$tmp"' EXIT
{
  echo "Written by \`$command\`."
  echo
  echo '```text'
} > "$tmp"
row() { printf "$@" | tee -a "$tmp"; }

row "%-13s %6s %8s %8s %8s %-9s %6s %10s %10s\n" blob "blob B" "scratch" ".text" ".rodata" task steps "mean" "max"
while read -r name blob_bytes scratch tasks; do
  MICROVALUE_BLOB="$out/$name.mvb" cargo build --release --bin serial --target-dir "$build" --quiet
  elf="$out/$name.elf"
  cp "$build/thumbv7em-none-eabihf/release/serial" "$elf"
  text=$(size -A "$elf" | awk '$1 == ".text" { print $2 }')
  rodata=$(size -A "$elf" | awk '$1 == ".rodata" { print $2 }')
  for task in $tasks; do
    read -r steps mean max < <(costs steps "runtime/firmware/$elf" "runtime/firmware/$out/$name.mvb" "$task" "$episodes")
    row "%-13s %6d %8d %8d %8d %-9s %6d %10d %10d\n" "$name" "$blob_bytes" "$scratch" "$text" "$rodata" "$task" "$steps" "$mean" "$max"
  done
done < "$out/manifest.txt"

{
  echo '```'
  echo
  echo "Toolchain: $(rustc -V); $(qemu-system-arm --version | head -n 1)."
} >> "$tmp"
chmod 644 "$tmp"
mv "$tmp" "$measurements/firmware-controllers.md"
