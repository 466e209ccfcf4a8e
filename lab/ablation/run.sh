#!/usr/bin/env bash
# One ablation run: trains the `rollout` learner on the FIT part of a system's D4RL-like
# training file (lab/ablation/split.py) with the given flags, then scores the trained
# model (hedged) and its best round without the hedge on the VAL part: episodes of the
# training file that the run never saw. The test file is not touched.
#
#   lab/ablation/run.sh NAME ENV SEED [train flags...]
#   RLSYSID=path/to/rlsysid to use another build; ABL=runs/ablation (default) for the folder
# A finished run (its val/eval.json exists) is not trained again.
set -euo pipefail
name=$1 env=$2 seed=$3
shift 3
bin=${RLSYSID:-target/release/rlsysid}
abl=${ABL:-runs/ablation}
data=$abl/data/$env-mixed-train-v2
run=$abl/$env/$name-s$seed
if [[ -f $run/val/eval.json ]]; then
  echo "$run: done"
  exit 0
fi
if [[ -f $run/checkpoint.safetensors && ! -f $run/model.safetensors ]]; then
  "$bin" train rollout --resume "$run" --threads 1 --no-progress
elif [[ ! -f $run/model.safetensors ]]; then
  "$bin" train rollout --data "$data-fit.hdf5" --eval-data "$data-val.hdf5" --seed "$seed" \
    --out "$run" --threads 1 --no-progress "$@"
fi
"$bin" eval --model "$run/model.safetensors" "$run/best.safetensors" --label hedged,unhedged \
  --data "$data-val.hdf5" --horizons 10,50,100,200,500 --out "$run/val" --no-progress --no-critics >/dev/null
python3 - "$run/val/eval.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
rows = [e for e in d["entries"] if e["model"] == "hedged"]
print(sys.argv[1] + ": hedged RMSE " + "  ".join(f"h={e['horizon']}: {e['rmse']['mean']:.4f}" for e in rows))
PY
