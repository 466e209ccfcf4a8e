#!/usr/bin/env bash
# Evaluates the shipped models of every env (data/models/<env>-{rollout,sac,sl}.safetensors)
# with `rlsysid eval` (which adds hold and constvel) on the bundled test file and, where it
# exists, on unseen generator episodes (runs/reference/unseen/, made by the command in
# scripts/reference/README.md), then writes the report's tables (scripts/models/report.py).
#   bash scripts/models/evaluate.sh            # → docs/results/models/
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=./target/release/rlsysid
out=docs/results/models
declare -A unseen=([hopper]=301 [walker2d]=302 [halfcheetah]=303)
for env in hopper walker2d halfcheetah; do
  models=(); labels=""
  for m in rollout sac sl; do
    f="data/models/$env-$m.safetensors"
    [ -f "$f" ] && { models+=("$f"); labels="${labels:+$labels,}$m"; }
  done
  [ ${#models[@]} -gt 0 ] || continue
  $bin eval --model "${models[@]}" --label "$labels" --data "data/$env-test-v2.hdf5" --min-len 500 \
    --horizons 10,50,100,200,500,1000 --out "$out/$env/test" --no-progress
  u="runs/reference/unseen/$env-test-seed${unseen[$env]}-v2.hdf5"
  if [ -f "$u" ]; then
    $bin eval --model "${models[@]}" --label "$labels" --data "$u" --min-len 500 \
      --horizons 10,50,100,200,500,1000 --out "$out/$env/unseen" --no-progress
  fi
done
python3 scripts/models/report.py "$out" > "$out/tables.md"
echo "tables: $out/tables.md"
