#!/usr/bin/env bash
# Evaluates the shipped models with `rlsysid eval` (which adds hold and constvel and the
# model-as-a-simulator rows), then writes the report's tables (lab/models/report.py):
# - scripted: data/models/<env>-{rollout,sac,sl}.safetensors on the bundled test file
#   (episodes >= 500 rows, h up to 1000) and, where it exists, on unseen generator episodes
#   (runs/reference/unseen/, made by the command in lab/pytorch/README.md);
# - mixed: data/models/<env>-mixed-{rollout,ensemble,sac}.safetensors on the D4RL-like
#   test file (episodes >= 100 rows, h up to 500).
#   bash lab/models/evaluate.sh [scripted|mixed|all]   # → docs/results/models/
set -euo pipefail
cd "$(dirname "$0")/../.."
which="${1:-all}"
case "$which" in scripted|mixed|all) ;; *) echo "usage: $0 [scripted|mixed|all]" >&2; exit 2 ;; esac
bin="${RLSYSID_BIN:-./target/release/rlsysid}"
out=docs/results/models
declare -A unseen=([hopper]=301 [walker2d]=302 [halfcheetah]=303)
# evaluate NAME MIN_LEN HORIZONS DATA OUT: every shipped data/models/NAME-<learner> file
evaluate() {
  local name="$1" min_len="$2" hs="$3" data="$4" dir="$5" models=() labels="" m f
  for m in rollout ensemble sac sl; do
    f="data/models/$name-$m.safetensors"
    [ -f "$f" ] && { models+=("$f"); labels="${labels:+$labels,}$m"; }
  done
  [ ${#models[@]} -gt 0 ] || return 0
  "$bin" eval --model "${models[@]}" --label "$labels" --data "$data" --min-len "$min_len" \
    --horizons "$hs" --out "$dir" --no-progress
}
for env in hopper walker2d halfcheetah; do
  if [ "$which" != mixed ]; then
    evaluate "$env" 500 10,50,100,200,500,1000 "data/$env-test-v2.hdf5" "$out/$env/test"
    u="runs/reference/unseen/$env-test-seed${unseen[$env]}-v2.hdf5"
    if [ -f "$u" ]; then evaluate "$env" 500 10,50,100,200,500,1000 "$u" "$out/$env/unseen"; fi
  fi
  if [ "$which" != scripted ]; then
    evaluate "$env-mixed" 100 10,50,100,200,500 "data/$env-mixed-test-v2.hdf5" "$out/$env-mixed/test"
  fi
done
# the per-level tables need h5py (the MuJoCo venv has it)
py=python3
[ -x .venv-torch/bin/python ] && py=.venv-torch/bin/python
"$py" lab/models/report.py "$out" > "$out/tables.md"
echo "tables: $out/tables.md"
