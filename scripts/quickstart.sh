#!/usr/bin/env bash
# The main job on the bundled data: train a forward model of Hopper with the `rollout`
# learner (the quick preset: 120 rounds, ≈ 3–4 min of training on 2 cores) on the D4RL-like Hopper file (random,
# medium, expert and medium-replay behaviour policies; the hopper hops metres forward),
# then evaluate it over rollout horizons on the D4RL-like test file beside the shipped
# model of the same recipe and the trivial predictors hold and constvel, and print its
# skill 1 − RMSE/RMSE_hold per horizon. Installs what it needs first.
#   bash scripts/quickstart.sh [RUN_DIR]      (default runs/hopper-quick)
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
run="${1:-runs/hopper-quick}"
bash scripts/setup.sh native
cargo build -q --release -p rlsysid
bin=./target/release/rlsysid
train=data/hopper-mixed-train-v2.hdf5
test=data/hopper-mixed-test-v2.hdf5
$bin info "$train"
if [ -f "$run/checkpoint.safetensors" ] && [ ! -f "$run/model.safetensors" ]; then
  echo "resuming the interrupted run in $run"
  $bin train --resume "$run"
elif [ ! -f "$run/model.safetensors" ]; then
  $bin train rollout --preset quick --data "$train" --eval-data "$test" --out "$run"
fi
models=("$run/model.safetensors")
labels="this-run"
if [ -f data/models/hopper-mixed-rollout.safetensors ]; then
  models+=(data/models/hopper-mixed-rollout.safetensors); labels="$labels,shipped-rollout"
fi
# the D4RL-like test file has one episode of >= 500 rows (its experts still fall): >= 100
$bin eval --model "${models[@]}" --label "$labels" --data "$test" --min-len 100 \
  --horizons 10,50,100,200,500 --out "$run/eval" --no-progress
python3 - "$run/eval/eval.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
rows = [e for e in d["entries"] if e["model"] == "this-run"]
print("skill of this run's model (1 − RMSE/RMSE_hold; 1 perfect, 0 = 'nothing moves'):")
fmt = lambda x: "-" if x is None else f"{x:.2f}"
print("  " + "  ".join(f"h={e['horizon']}: {fmt(e['skill'])}" for e in rows))
print("  " + "  ".join(f"h={e['horizon']}: RMSE {e['rmse']['mean']:.3f} vs hold {e['hold_rmse']:.3f}" for e in rows))
PY
echo "report: $run/eval/eval.md, plots: $run/eval/*.png"
echo "model: $run/model.safetensors, training log: $run/metrics.jsonl"
