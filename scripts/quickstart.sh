#!/usr/bin/env bash
# The main job on the bundled data: train a forward model of Hopper with SAC (the `quick`
# preset, a few minutes on 2 cores), then evaluate it over rollout horizons on the bundled
# test file against the shipped supervised model. Installs what it needs first.
#   bash scripts/quickstart.sh [RUN_DIR]      (default runs/hopper-quick)
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
run="${1:-runs/hopper-quick}"
bash scripts/setup.sh native
cargo build -q --release -p rlsysid
bin=./target/release/rlsysid
$bin info data/hopper-train-v2.hdf5
if [ -f "$run/checkpoint.safetensors" ] && [ ! -f "$run/model.safetensors" ]; then
  echo "resuming the interrupted run in $run"
  $bin train --resume "$run"
elif [ ! -f "$run/model.safetensors" ]; then
  $bin train --preset quick --data data/hopper-train-v2.hdf5 --eval-data data/hopper-test-v2.hdf5 --out "$run"
fi
if $bin eval --help >/dev/null 2>&1; then
  models=("$run/model.safetensors")
  [ -f data/models/hopper-sl.safetensors ] && models+=(data/models/hopper-sl.safetensors)
  $bin eval --model "${models[@]}" --data data/hopper-test-v2.hdf5 --min-len 100 --out "$run/eval"
  echo "report: $run/eval/eval.md, plots: $run/eval/*.png"
fi
echo "model: $run/model.safetensors, training log: $run/metrics.jsonl"
