#!/usr/bin/env bash
# The shipped D4RL-like `rollout` models and ensembles of all three systems, with the
# `rollout` learner's defaults (quick preset: 3 × 128, standardised coordinates) trained
# for 180 rounds instead of the preset's 120 (on held-out training episodes of Hopper the
# error at h = 10 and 50 still falls from 120 to 180 rounds: docs/results/models.md, "Short
# horizons"): for each system five runs (seeds 0–4, one thread each, P at a time) on data/<env>-mixed-train-v2.hdf5, then seed 0 copied to
# data/models/<env>-mixed-rollout.safetensors and the five combined into
# data/models/<env>-mixed-ensemble.safetensors with a spread scale fitted on the training
# episodes the members held out. An interrupted run resumes from its checkpoint; a finished
# one is not trained again.
#
#   bash lab/models/train-mixed.sh [ENV...]      (default: hopper walker2d halfcheetah)
#   P=2 RUNS=runs/mixed RLSYSID=target/release/rlsysid
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${RLSYSID:-target/release/rlsysid}
runs=${RUNS:-runs/mixed}
P=${P:-2}
envs=("$@")
[ ${#envs[@]} -gt 0 ] || envs=(hopper walker2d halfcheetah)
mkdir -p "$runs"
one() {
  local env=$1 s=$2 dir=$runs/$1-s$2
  if [ -f "$dir/model.safetensors" ]; then return 0; fi
  if [ -f "$dir/checkpoint.safetensors" ]; then
    "$bin" train --resume "$dir" --threads 1 --no-progress
  else
    "$bin" train rollout --data "data/$env-mixed-train-v2.hdf5" --eval-data "data/$env-mixed-test-v2.hdf5" \
      --rounds 180 --seed "$s" --out "$dir" --threads 1 --no-progress
  fi
}
export -f one
export bin runs
for env in "${envs[@]}"; do for s in 0 1 2 3 4; do echo "$env $s"; done; done |
  xargs -P "$P" -L 1 bash -c 'one "$0" "$1" > "$runs/$0-s$1.log" 2>&1 || { echo "$0 seed $1 failed: $runs/$0-s$1.log" >&2; exit 255; }'
for env in "${envs[@]}"; do
  cp "$runs/$env-s0/model.safetensors" "data/models/$env-mixed-rollout.safetensors"
  "$bin" ensemble --out "data/models/$env-mixed-ensemble.safetensors" --force \
    "$runs/$env"-s{0,1,2,3,4}/model.safetensors \
    --calibrate-on "data/$env-mixed-train-v2.hdf5" --calibrate-holdout 0.2 --min-len 100 \
    --calibrate-horizons 10,50,100,500 | tee "$runs/$env-ensemble.txt"
done
