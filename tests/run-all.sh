#!/usr/bin/env bash
# The one test command (README): installs what it needs, then runs every test,
# the bare-metal builds and the firmware checks.
set -euo pipefail
cd "$(dirname "$0")/.."
# Incremental caches double the size of the target directory and buy nothing on a one-off run.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
# Absolute: the tests run in their package's directory and are handed paths under it.
target_dir="$(realpath -m "${CARGO_TARGET_DIR:-target}")"
report_disk() { echo "== disk: $(df -h --output=avail . | tail -1 | tr -d ' ') free, target $(du -sh "$target_dir" 2>/dev/null | cut -f1)"; }
trap report_disk EXIT
report_disk
# Each step's header with the minutes and seconds since the start, so a slow step shows.
step() { printf '== [%d:%02d] %s\n' $((SECONDS / 60)) $((SECONDS % 60)) "$1"; }

step "toolchain"
bash runtime/firmware/install-toolchain.sh

step "runtime on bare metal (Cortex-M4F and Cortex-M0), no-panic lints"
cargo build -p microvalue-runtime --target thumbv7em-none-eabihf
cargo build -p microvalue-runtime --target thumbv6m-none-eabi
cargo clippy -p microvalue-runtime --lib --target thumbv7em-none-eabihf -- -D warnings

step "runtime and C ABI with their minimum Rust (rust-version of runtime/Cargo.toml)"
rust_version() { sed -n 's/^rust-version = "\([0-9.]*\)".*/\1/p' "$1"; }
msrv=$(rust_version runtime/Cargo.toml)
[[ $msrv =~ ^[0-9]+\.[0-9]+$ ]] || { echo "runtime/Cargo.toml: no rust-version = \"X.Y\"" >&2; exit 1; }
[[ $(rust_version runtime/capi/Cargo.toml) == "$msrv" ]] ||
  { echo "runtime/capi/Cargo.toml: rust-version differs from the runtime's $msrv" >&2; exit 1; }
toolchains=$(rustup toolchain list)
grep -q "^$msrv-" <<<"$toolchains" || rustup toolchain install "$msrv" --profile minimal
msrv_targets=$(rustup +"$msrv" target list --installed)
for target in thumbv7em-none-eabihf thumbv6m-none-eabi; do
  grep -qx "$target" <<<"$msrv_targets" || rustup target add --toolchain "$msrv" "$target"
done
rustup run "$msrv" cargo check -p microvalue-runtime -p microvalue-capi \
  --target thumbv7em-none-eabihf --target-dir "$target_dir/msrv"
rustup run "$msrv" cargo check -p microvalue-runtime --target thumbv6m-none-eabi \
  --target-dir "$target_dir/msrv"

step "runtime and C ABI API docs, warnings (broken links) as errors"
RUSTDOCFLAGS="-D warnings" cargo doc -p microvalue-runtime -p microvalue-capi --no-deps

step "fuzz target compiles (fuzzing itself needs nightly and cargo-fuzz: README)"
cargo check --manifest-path runtime/fuzz/Cargo.toml --target-dir "$target_dir/fuzz-check"

step "C ABI static library on bare metal (Cortex-M4F)"
cargo build -p microvalue-capi --release --target thumbv7em-none-eabihf

step "firmware (thumbv7em-none-eabihf, qemu mps2-an386)"
(cd runtime/firmware && cargo build --release --target-dir target)

step "Python with NumPy for the .npz check (sim-host/tests/npz_numpy.rs)"
npz_venv="$target_dir/npz-venv"
python3 -m venv "$npz_venv"
"$npz_venv/bin/pip" install -q numpy==2.3.5
export MICROVALUE_PYTHON="$npz_venv/bin/python"

step "Python for the package's tests and the Minari import check (python/tests/requirements.txt)"
py_venv="$target_dir/py-venv"
python3 -m venv "$py_venv"
"$py_venv/bin/pip" install -q -r python/tests/requirements.txt
export MICROVALUE_MINARI_PYTHON="$py_venv/bin/python"

step "clippy, every crate and target of the workspace"
cargo clippy --workspace --all-targets -- -D warnings

step "workspace tests (the firmware in qemu against the host: tests/tests/firmware_qemu.rs)"
cargo test --workspace

step "Python package: its wheel (maturin), installed in the venv, and its tests (python/tests)"
# The dev profile optimises the dependencies and the heavy workspace crates (Cargo.toml);
# with the features python/Cargo.toml names, the wheel links the test build's compiled
# dependencies instead of compiling them again.
rm -rf "$target_dir/wheels"
"$py_venv/bin/maturin" build --quiet --profile dev --manifest-path python/Cargo.toml \
  --interpreter "$py_venv/bin/python" --out "$target_dir/wheels"
"$py_venv/bin/pip" install -q --force-reinstall --no-deps "$target_dir"/wheels/microvalue-*.whl
"$py_venv/bin/pip" check
"$py_venv/bin/pytest" -q python/tests

step "firmware measurements"
bash runtime/firmware/measure.sh
