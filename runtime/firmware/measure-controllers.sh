#!/usr/bin/env bash
# Instructions per control step of the serial firmware running the default
# regions4 controllers on the emulated Cortex-M4 (qemu mps2-an386,
# -icount shift=0; the firmware's SysTick count of each step, 40
# instructions per tick), over whole regions4 episodes driven from the host
# (processor in the loop); with the blob bytes and the controller's scratch,
# and the serial firmware's own flash (.text + .rodata), the same for every
# blob: one build serves them all, each blob loaded into the firmware's blob
# region by qemu's generic loader (`start_serial` in sim-host/cli/src/pil/firmware.rs).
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
cargo build --release --bin serial --target-dir "$build" --quiet
elf="$build/thumbv7em-none-eabihf/release/serial"
llvm_bin="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin"
section() { "$llvm_bin/llvm-size" -A "$elf" | awk -v s="$1" '$1 == s { print $2 }'; }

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

row "serial firmware without its blob: .text %d B, .rodata %d B\n\n" "$(section .text)" "$(section .rodata)"
row "%-13s %6s %8s %-9s %6s %10s %10s\n" blob "blob B" "scratch" task steps "mean" "max"
while read -r name blob_bytes scratch tasks; do
  for task in $tasks; do
    read -r steps mean max < <(costs steps "runtime/firmware/$elf" "runtime/firmware/$out/$name.mvb" "$task" "$episodes")
    row "%-13s %6d %8d %-9s %6d %10d %10d\n" "$name" "$blob_bytes" "$scratch" "$task" "$steps" "$mean" "$max"
  done
done < "$out/manifest.txt"

{
  echo '```'
  echo
  echo "Toolchain: $(rustc -V); $(qemu-system-arm --version | head -n 1)."
} >> "$tmp"
chmod 644 "$tmp"
mv "$tmp" "$measurements/firmware-controllers.md"
