#!/usr/bin/env bash
# The offline-RL references, one process at a time at nice 19 (2 cores shared with
# compilers): behaviour policies, then TD3+BC and IQL seed 0 per env, BC seed 0, then
# seeds 1 and 2. Finished (env, method, seed) results are skipped, interrupted runs resume
# from their last checkpoint, so the same command continues after a kill. After every
# result: lab/offline/summary.py, and (COMMIT=1, the default) a commit of
# docs/results/offline/references/ only.
#
#   nohup bash lab/offline/run.sh > runs/offline/driver.log 2>&1 &
#   STEPS=20000 SEEDS="0 1 2" COMMIT=0 bash lab/offline/run.sh
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
STEPS="${STEPS:-20000}"
SEEDS="${SEEDS:-0 1 2}"
COMMIT="${COMMIT:-1}"
PY="$ROOT/.venv-torch/bin/python"
RES=docs/results/offline/references
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONWARNINGS=ignore
mkdir -p runs/offline

commit() {
  python3 lab/offline/summary.py || return 0
  [ "$COMMIT" = 1 ] || return 0
  for _ in 1 2 3 4 5 6 7 8 9 10; do
    if git add -- "$RES" 2>/dev/null; then
      if git diff --cached --quiet -- "$RES"; then return 0; fi
      git commit -q -m "offline references: $1" -- "$RES" && { echo "committed: $1"; return 0; }
    fi
    sleep 15   # another engineer's git may hold the index lock
  done
  echo "commit failed: $1"
}

job() {  # env method seed
  local log="runs/offline/$1/$2-s$3.log"
  mkdir -p "runs/offline/$1"
  echo "$(date -u +%FT%TZ) start $1 $2 s$3 ($STEPS updates)"
  if nice -n 19 "$PY" lab/offline/references.py --env "$1" --method "$2" --seed "$3" \
      --steps "$STEPS" >> "$log" 2>&1; then
    grep -E "^$1 " "$log" | tail -1
    commit "$1 $2 s$3, $STEPS updates"
  else
    echo "$(date -u +%FT%TZ) FAILED $1 $2 s$3 (see $log)"
  fi
}

for env in hopper walker2d halfcheetah; do
  log="runs/offline/$env/behaviour.log"; mkdir -p "runs/offline/$env"
  echo "$(date -u +%FT%TZ) behaviour policies $env"
  nice -n 19 "$PY" lab/offline/references.py --env "$env" --method behaviour >> "$log" 2>&1 \
    && grep -E "^$env " "$log" | tail -3
done
commit "behaviour policies, deterministic, seeds 10000-10009"

for seed in $SEEDS; do
  for env in hopper walker2d halfcheetah; do
    job "$env" td3bc "$seed"
    job "$env" iql "$seed"
  done
  for env in hopper walker2d halfcheetah; do
    job "$env" bc "$seed"
  done
done
echo "$(date -u +%FT%TZ) driver done"
