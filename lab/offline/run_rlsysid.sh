#!/usr/bin/env bash
# The offline policies learned inside rlsysid's models, trained and evaluated as the
# references are: for each training seed and system, `rlsysid offline` on the system's
# mixed training file in its shipped ensemble (20 000 updates, the references' budget),
# then lab/offline/evaluate.py in real MuJoCo on the references' evaluation seeds
# 10000 … 10009. Finished results are skipped and a killed run resumes from its last
# checkpoint, so the same command continues. After every result: summary.py and (COMMIT=1,
# the default) a commit of the result only. Seed 0's policies of Walker2d and HalfCheetah
# are the shipped ones, data/policies/<env>-offline.safetensors (COPY=1, the default).
#
#   cargo build --release -p rlsysid && nohup bash lab/offline/run_rlsysid.sh > runs/offline/rlsysid.log 2>&1 &
#
# The settings that differ by system are --select (below) and TD3+BC's α (the weight of
# the Q term against behaviour cloning), chosen per system from {0, 1, 2.5} on real episodes of the
# development reset seeds 20000 … 20009 (docs/results/offline/development/), never on the
# evaluation seeds: on HalfCheetah the Q term exploits the model (its real return fell to
# 294 at α = 2.5 while the model promised 5 997), on Walker2d it is what beats cloning
# (3 924 against 895 at α = 0), on Hopper cloning the best episodes alone did as well.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
SEEDS="${SEEDS:-0 1 2}"
ENVS="${ENVS:-hopper walker2d halfcheetah}"
COMMIT="${COMMIT:-1}"
COPY="${COPY:-1}"
BIN="$ROOT/target/release/rlsysid"
PY="$ROOT/.venv-torch/bin/python"
RES=docs/results/offline/references
export OMP_NUM_THREADS=1 PYTHONWARNINGS=ignore
declare -A ALPHA=([hopper]=0 [walker2d]=2.5 [halfcheetah]=0)
# The rule of keeping a scored actor, chosen the same way (docs/results/offline/scored-dev/):
# on Walker2d the penalised rule kept a falling actor for 2 of 9 development training seeds
# and members-mean for none; on HalfCheetah members-mean keeps an early, worse actor.
declare -A SELECT=([hopper]=penalised [walker2d]=members-mean [halfcheetah]=penalised)
mkdir -p runs/offline/rlsysid

commit() {  # message paths...
  local msg="$1"; shift
  [ "$COMMIT" = 1 ] || return 0
  for _ in 1 2 3 4 5 6 7 8 9 10; do
    if git add -- "$@" 2>/dev/null; then
      if git diff --cached --quiet -- "$@"; then return 0; fi
      git commit -q -m "$msg" -- "$@" && { echo "committed: $msg"; return 0; }
    fi
    sleep 15   # another engineer's git may hold the index lock
  done
  echo "commit failed: $msg"
}

for seed in $SEEDS; do
  for env in $ENVS; do
    res="$RES/$env/rlsysid-offline-s$seed.json"
    run="runs/offline/rlsysid/$env-s$seed"
    [ -f "$res" ] && { echo "$res exists, skipped"; continue; }
    echo "$(date -u +%FT%TZ) train $env s$seed (alpha ${ALPHA[$env]})"
    if [ -f "$run/checkpoint.safetensors" ] && [ ! -f "$run/policy-last.safetensors" ]; then
      nice -n 5 "$BIN" offline --resume "$run" --no-progress || { echo "FAILED $env s$seed"; continue; }
    elif [ ! -f "$run/policy-last.safetensors" ]; then
      rm -rf "$run"
      nice -n 5 "$BIN" offline --model "data/models/$env-mixed-ensemble.safetensors" \
        --data "data/$env-mixed-train-v2.hdf5" --out "$run" --seed "$seed" --alpha "${ALPHA[$env]}" --select "${SELECT[$env]}" \
        --no-progress || { echo "FAILED $env s$seed"; continue; }
    fi
    nice -n 5 "$PY" lab/offline/evaluate.py --env "$env" --run "$run" | tail -1
    python3 lab/offline/summary.py > /dev/null
    paths=("$res" "$RES/README.md")
    # Hopper's shipped policy is the one trained in the ensemble trained on the falls
    # (lab/offline/README.md, "The shipped Hopper policy"), not this run's
    if [ "$seed" = 0 ] && [ "$COPY" = 1 ] && [ "$env" != hopper ]; then
      cp "$run/policy.safetensors" "data/policies/$env-offline.safetensors"
      paths+=("data/policies/$env-offline.safetensors")
    fi
    commit "offline policy: $env seed $seed in its ensemble, evaluated in real MuJoCo" "${paths[@]}"
  done
done
echo "$(date -u +%FT%TZ) done"
