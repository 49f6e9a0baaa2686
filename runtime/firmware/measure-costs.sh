#!/usr/bin/env bash
# Instructions on the emulated Cortex-M4 (qemu mps2-an386, -icount shift=0,
# SysTick: 1 tick = 40 instructions) of dense layers of several shapes and
# of the WVF and DVF networks at several widths, from the blobs that
# tests/examples/cost_blobs.rs writes; and the control-step costs they
# imply for goal-set sizes (WVF) and sample and step counts (DVF).
# Prints the tables and writes them to docs/measurements/firmware-costs.md (atomically).
# Usage: bash runtime/firmware/measure-costs.sh
set -euo pipefail
measurements="$(cd "$(dirname "$0")/../.." && pwd)/docs/measurements"
cd "$(dirname "$0")"
bash install-toolchain.sh
out=target/costs
mkdir -p "$out"
(cd ../.. && cargo run -q -p microvalue-tests --example cost_blobs -- "runtime/firmware/$out")

# One build of `ops` for every blob: qemu's generic loader puts each blob in the firmware's
# blob region, whose start the linker script exports as `__blob_start`.
cargo build --release --bin ops --target-dir target/costs-build --quiet
ops=target/costs-build/thumbv7em-none-eabihf/release/ops
llvm_bin="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin"
blob_region=0x$("$llvm_bin/llvm-nm" "$ops" | awk '$3 == "__blob_start" { print $1 }')

run_ops() { # blob name -> ops output
  timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -display none -monitor none \
    -serial null -semihosting-config enable=on,target=native -icount shift=0 \
    -kernel "$ops" -device "loader,file=$out/$1.mvb,addr=$blob_region,force-raw=on" > "$out/$1.ops"
  grep -qx done "$out/$1.ops" || { echo "ops failed on $1:"; cat "$out/$1.ops"; exit 1; }
}

report() {
  echo "dense layers, instructions per multiply-accumulate (the op in a run, decoding it included):"
  run_ops layers
  awk 'NR == FNR { if ($1 == "layer") { key = $2 " " $3; dims[key] = $4 "x" $5; macs[key] = $4 * $5 } next }
    $1 == "repeat" { repeat = $2 }
    $1 == "op" && (($2 " " $3) in macs) { ticks[$2 " " $3] = $4 / repeat }
    END {
      printf "  %-8s %8s %8s %8s\n", "in x out", "f32", "w8", "w8a8"
      n = split("12x64 64x162 162x48 48x48 48x128 128x128", order, " ")
      for (k in ticks) { split(k, parts, " "); sub("layers-", "", parts[1]); per[dims[k] " " parts[1]] = ticks[k] * 40 / macs[k] }
      for (i = 1; i <= n; i++) printf "  %-8s %8.2f %8.2f %8.2f\n", order[i], per[order[i] " f32"], per[order[i] " w8"], per[order[i] " w8a8"]
    }' "$out/manifest.txt" "$out/layers.ops"

  echo "WVF (q: 12 -> W -> W -> 6 heads x 27, ReLU; behaviour: 6 -> W -> W -> 27), instructions:"
  printf "  %5s %6s %10s %10s %10s %12s   per control step = goals x q + behaviour (f32 behaviour)\n" W mode "q pass" behaviour scratch ""
  for width in 32 64 128; do
    run_ops "wvf-$width"
    awk -v w="$width" '$1 == "scratch" || $1 == "blob" { if ($1 == "blob") scratch = $4 }
      $1 == "run" { run[$2] = $3 * 40 }
      END {
        for (m = 1; m <= 3; m++) {
          mode = (m == 1 ? "f32" : m == 2 ? "w8" : "w8a8"); q = run["q-" mode]; b = run["behaviour-f32"]
          printf "  %5d %6s %10d %10d %10d   goals 1: %8d  4: %8d  8: %8d  16: %9d\n", w, mode, q, b, scratch, q + b, 4 * q + b, 8 * q + b, 16 * q + b
        }
      }' "$out/wvf-$width.ops"
  done

  echo "DVF (denoiser with one residual block, condition 33 -> h, timestep embedding -> h), instructions:"
  echo "  per control step = 27 x N x K denoiser + 27 condition + K timestep passes"
  for h in 16 32 48; do
    run_ops "dvf-$h"
    awk -v h="$h" '$1 == "blob" { scratch = $4 } $1 == "run" { run[$2] = $3 * 40 }
      END {
        c = run["condition-f32"]; t = run["timestep-f32"]
        printf "  h %2d: denoiser f32 %6d, w8 %6d; condition %5d; timestep %5d; scratch %d B\n", h, run["denoiser-f32"], run["denoiser-w8"], c, t, scratch
        split("1 1 2 1 2 2 4 2 4 4 8 4", nk, " ")
        for (m = 1; m <= 2; m++) {
          mode = (m == 1 ? "f32" : "w8"); d = run["denoiser-" mode]; line = ""
          for (i = 1; i <= 12; i += 2) { n = nk[i]; k = nk[i + 1]; line = line sprintf("  N%d K%d: %9d", n, k, 27 * n * k * d + 27 * c + k * t) }
          printf "    %-4s%s\n", mode, line
        }
      }' "$out/dvf-$h.ops"
  done
}

# The tables stream to stdout and into a file beside the result, renamed into place at the end.
mkdir -p "$measurements"
tmp=$(mktemp "$measurements/.firmware-costs.md.XXXXXX")
trap 'rm -f "$tmp"' EXIT
{
  echo 'Written by `bash runtime/firmware/measure-costs.sh`.'
  echo
  echo '```text'
} > "$tmp"
report | tee -a "$tmp"
{
  echo '```'
  echo
  echo "Toolchain: $(rustc -V); $(qemu-system-arm --version | head -n 1)."
} >> "$tmp"
chmod 644 "$tmp"
mv "$tmp" "$measurements/firmware-costs.md"
