#!/usr/bin/env bash
# Evaluates the shipped models of the D4RL-like files (data/models/<env>-mixed-*.safetensors:
# rollout, ensemble, SAC where it exists) with `rlsysid eval` (which adds hold and constvel,
# and the model-as-a-simulator rows) on each system's D4RL-like test file, episodes of
# >= 100 rows, h = 10 ... 500.
#   bash scripts/models/evaluate-mixed.sh        # → docs/results/models/<env>-mixed/test/
set -euo pipefail
cd "$(dirname "$0")/../.."
bin="${RLSYSID_BIN:-./target/release/rlsysid}"
out=docs/results/models
for env in hopper walker2d halfcheetah; do
  models=(); labels=""
  for m in rollout ensemble sac; do
    f="data/models/$env-mixed-$m.safetensors"
    [ -f "$f" ] && { models+=("$f"); labels="${labels:+$labels,}$m"; }
  done
  [ ${#models[@]} -gt 0 ] || continue
  "$bin" eval --model "${models[@]}" --label "$labels" --data "data/$env-mixed-test-v2.hdf5" --min-len 100 \
    --horizons 10,50,100,200,500 --out "$out/$env-mixed/test" --no-progress
done
