#!/usr/bin/env bash
# The main job on the bundled data: train a forward model of Hopper with the `rollout`
# learner (the quick preset: ≈ 3–4 min on 2 cores), then evaluate it over rollout horizons
# on the bundled test file beside the shipped models (the paper's SAC and SL, and the
# shipped rollout model) and the trivial predictors hold and constvel, and print its skill
# 1 − RMSE/RMSE_hold per horizon. Installs what it needs first.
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
  $bin train --algo rollout --preset quick --data data/hopper-train-v2.hdf5 --eval-data data/hopper-test-v2.hdf5 --out "$run"
fi
models=("$run/model.safetensors")
labels="this-run"
for m in rollout sac sl; do
  if [ -f "data/models/hopper-$m.safetensors" ]; then
    models+=("data/models/hopper-$m.safetensors"); labels="$labels,shipped-$m"
  fi
done
$bin eval --model "${models[@]}" --label "$labels" --data data/hopper-test-v2.hdf5 --min-len 500 \
  --horizons 10,50,100,200,500,1000 --out "$run/eval" --no-progress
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
