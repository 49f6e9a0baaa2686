#!/usr/bin/env bash
# Import speed and memory: 1,000,000 transitions (20,000 episodes of 50 steps) of a logged
# noisy reach, as an .npz with D4RL-style keys and as a Minari-layout HDF5 file, each imported
# with the release binary under /usr/bin/time; writes docs/measurements/import.md.
#   bash sim-host/measure-import.sh
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir="$(realpath -m "${CARGO_TARGET_DIR:-target}")"
bash runtime/firmware/install-toolchain.sh
cargo build --release -p microvalue-cli --bin microvalue --quiet
venv="$target_dir/minari-venv"
[[ -x $venv/bin/python ]] || python3 -m venv "$venv"
"$venv/bin/pip" install -q -r sim-host/tests/data/minari-requirements.txt
work="$target_dir/tmp/import-bench"
rm -rf "$work"
mkdir -p "$work"
"$venv/bin/python" sim-host/tests/data/make_large.py "$work" 20000 50
out=docs/measurements/import.md
measure() { # FORMAT INPUT -> a table row
  local log="$work/$1.time"
  /usr/bin/time -v "$target_dir/release/microvalue" import "$1" "$2" --out "$work/$1.mvd" \
    --success-distance 0.05 --goal-step 0.05 >"$work/$1.out" 2>"$log"
  local wall rss transitions
  wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$log")
  rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$log")
  transitions=$(grep -o '[0-9]* transitions' "$work/$1.out" | cut -d' ' -f1)
  echo "| \`$1\` | $transitions | $(du -sm "$2" | cut -f1) MB | $wall | $((rss / 1024)) MB |"
}
rows=$(measure npz "$work/large.npz"; measure minari "$work/large")
{
  echo "<!-- written by: bash sim-host/measure-import.sh -->"
  echo "# Import speed and memory"
  echo
  echo "\`microvalue import\` (release build) of one logged noisy reach, 20,000 episodes of 50"
  echo "steps (observation 6, goal 3, action 3; \`sim-host/tests/data/make_large.py\`), in both"
  echo "formats. Wall time (m:ss) and peak resident memory as \`/usr/bin/time -v\` reports them,"
  echo "on $(nproc) cores."
  echo
  echo "| format | transitions | input | wall time | peak memory |"
  echo "|---|---|---|---|---|"
  echo "$rows"
} >"$out.tmp"
mv "$out.tmp" "$out"
cat "$out"
