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
# Then the device DVF's step broken down: its denoiser pass op by op, the step into network
# passes and the rest, and the method's N = 8, K = 4 against the 6.7 M budget (dvf-breakdown.py).
# Prints the tables and writes them to docs/measurements/firmware-controllers.md (atomically).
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
    [[ $name != dvf24-w8a8 || -n ${device_step:-} ]] || device_step=$mean
  done
done < "$out/manifest.txt"

# The device DVF's step broken down (dvf-breakdown.py): the `ops` firmware (one build for any
# blob, as measure-costs.sh runs it) counts its ops, `inspect --json` names them.
cargo build --release --bin ops --target-dir target/costs-build --quiet
ops=target/costs-build/thumbv7em-none-eabihf/release/ops
blob_region=0x$("$llvm_bin/llvm-nm" "$ops" | awk '$3 == "__blob_start" { print $1 }')
timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -display none -monitor none \
  -serial null -semihosting-config enable=on,target=native -icount shift=0 -kernel "$ops" \
  -device "loader,file=$out/dvf24-w8a8.mvb,addr=$blob_region,force-raw=on" > "$out/dvf24-w8a8.ops"
grep -qx done "$out/dvf24-w8a8.ops" || { echo "ops failed:"; cat "$out/dvf24-w8a8.ops"; exit 1; }
(cd ../.. && cargo run -q --release -p microvalue-cli --bin microvalue -- inspect --json \
  "runtime/firmware/$out/dvf24-w8a8.mvb") > "$out/dvf24-w8a8.json"
row "\ndvf24-w8a8, the device DVF in w8a8 (first task above), broken down (dvf-breakdown.py):\n"
python3 dvf-breakdown.py "$out/dvf24-w8a8.ops" "$out/dvf24-w8a8.json" "$device_step" | tee -a "$tmp"

{
  echo '```'
  echo
  echo "Toolchain: $(rustc -V); $(qemu-system-arm --version | head -n 1)."
} >> "$tmp"
chmod 644 "$tmp"
mv "$tmp" "$measurements/firmware-controllers.md"
