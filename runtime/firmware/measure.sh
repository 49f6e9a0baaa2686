#!/usr/bin/env bash
# Measures the runtime on the emulated Cortex-M4 (qemu mps2-an386):
# flash and RAM of the firmware (llvm-size), the runtime's stack (painting),
# and instructions per multiply-accumulate of the bench dense layers in each
# mode (SysTick under `-icount shift=0`: 1 tick = 40 instructions), and their
# dynamic instruction mix (instruction-mix.py: qemu's execution log).
# Prints the result and writes it to docs/measurements/firmware.md (atomically).
# Usage: bash runtime/firmware/measure.sh
set -euo pipefail
measurements="$(cd "$(dirname "$0")/../.." && pwd)/docs/measurements"
cd "$(dirname "$0")"
bash install-toolchain.sh

cargo build --release --target-dir target --quiet
cargo build --release --bin minimal --config 'profile.release.opt-level="s"' --target-dir target/opt-s --quiet
elf=target/thumbv7em-none-eabihf/release/microvalue-firmware
minimal=target/thumbv7em-none-eabihf/release/minimal
minimal_s=target/opt-s/thumbv7em-none-eabihf/release/minimal
llvm_bin="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin"

section() { "$llvm_bin/llvm-size" -A "${2:-$elf}" | awk -v s="$1" '$1 == s { print $2 }'; }
text=$(section .text)
rodata=$(section .rodata)
vectors=$(section .vector_table)
data=$(section .data)
bss=$(section .bss)
blobs=$(cat golden/*.mvb | wc -c)
runtime_symbols=$("$llvm_bin/llvm-nm" --print-size --size-sort --radix=d -C "$elf" \
  | awk '/microvalue_runtime::/ { sum += $2 } END { print sum + 0 }')

output=$(qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -display none -monitor none \
  -serial null -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf")
grep -qx done <<<"$output" || { echo "firmware failed:"; echo "$output"; exit 1; }
mix=$(python3 instruction-mix.py "$elf" "$llvm_bin/llvm-nm")

mixed_blob=$(wc -c < golden/mixed.mvb)
report() {
  echo "runtime alone (src/bin/minimal.rs: load the mixed blob, run every network; no printing), thumbv7em-none-eabihf, LTO"
  echo "  opt-level 3:   .text $(section .text "$minimal") B, .rodata $(section .rodata "$minimal") B (blob $mixed_blob B), .data + .bss $(( $(section .data "$minimal") + $(section .bss "$minimal") )) B"
  echo "  opt-level s:   .text $(section .text "$minimal_s") B, .rodata $(section .rodata "$minimal_s") B (blob $mixed_blob B), .data + .bss $(( $(section .data "$minimal_s") + $(section .bss "$minimal_s") )) B"
  echo "golden-check firmware (src/main.rs, release, opt-level 3, LTO), thumbv7em-none-eabihf"
  echo "  flash: .text $text B (symbols named microvalue_runtime:: $runtime_symbols B; inlining moves code between crates), .rodata $rodata B (golden blobs $blobs B), .vector_table $vectors B"
  echo "  RAM:   .data $data B, .bss $bss B (scratch arena included)"
  awk '/^memory/ { printf "  Model struct %d B, scratch arena %d B\n", $3, $5 }' <<<"$output"
  awk '/^stack/ { printf "  stack (painting, 32 B resolution), %s blob: Model::from_bytes %d B, deepest Executor::run %d B\n", $2, $4, $6 }' <<<"$output"
  echo "dense layers (inputs x outputs), instructions, decoding the op included (SysTick ticks x 40 of the"
  echo "network's run less those of its run without the layer, its last op):"
  awk '/^ticks .* last-op/ {
    instructions = ($7 - $5) * 40
    printf "  %-8s %-11s %7d instructions, %.2f per multiply-accumulate\n", $11, $2, instructions, instructions / $9
  }' <<<"$output"
  echo "whole golden networks (case 0), instructions:"
  awk '/^ticks mix-.* run/ { printf "  %-11s %7d\n", $2, $4 * 40 }' <<<"$output"
  echo "dense layers' instruction mix (instruction-mix.py: qemu -d in_asm,exec between the mix_start/mix_end"
  echo "markers: the run of all ops less the run without the last), SysTick's count and the difference (+-80):"
  sed 's/^/  /' <<<"$mix"
}

result=$(report)
printf '%s\n' "$result"

# The file: the command, the printed result, the toolchain; written beside, then renamed.
mkdir -p "$measurements"
tmp=$(mktemp "$measurements/.firmware.md.XXXXXX")
trap 'rm -f "$tmp"' EXIT
{
  echo 'Written by `bash runtime/firmware/measure.sh`.'
  echo
  echo '```text'
  printf '%s\n' "$result"
  echo '```'
  echo
  echo "Toolchain: $(rustc -V); $(qemu-system-arm --version | head -n 1)."
} > "$tmp"
chmod 644 "$tmp"
mv "$tmp" "$measurements/firmware.md"
