#!/usr/bin/env bash
# How rlsysid grows with the data: info, eval (h = 50 and 500, the shipped Hopper model),
# every learner's quick training (rollout, sac, sl: a fixed number of updates), the
# 5-member ensemble's evaluation and an ensemble's calibration, on 100 k rows (one file), 1 M (one file) and 4 M rows (four 1 M
# files given together, as D4RL's medium + expert + replay files are), with the wall time
# and the peak memory (GNU time's maximum resident set) of each command. One thread each,
# so that the numbers do not depend on what else the machine runs beside it (its load
# still moves wall times; the memory does not move).
#
# The files are D4RL-size Hopper files made by lab/datagen/make_big.py (simulated
# episodes tiled; never committed): they are made in DIR where missing (needs the MuJoCo
# venv .venv-torch, lab/pytorch/setup.sh). Several minutes per size.
#   bash scripts/bench-scaling.sh DIR [OUT.md]
set -euo pipefail
cd "$(dirname "$0")/.."
dir="${1:?usage: $0 DIR [OUT.md]}"
out="${2:-/dev/stdout}"
mkdir -p "$dir"
bin="${RLSYSID_BIN:-target/release/rlsysid}"
[ -x "$bin" ] || cargo build -q --release -p rlsysid
make() { # make FILE ROWS SEED
  [ -f "$1" ] && return 0
  .venv-torch/bin/python lab/datagen/make_big.py "$1" --rows "$2" --seed "$3" --sim-steps 10000 >&2
}
make "$dir/hopper-100k-v2.hdf5" 100000 7
for s in 7 8 9 10; do make "$dir/hopper-big-s$s-v2.hdf5" 1000000 "$s"; done
declare -A files=(
  [100k]="$dir/hopper-100k-v2.hdf5"
  [1M]="$dir/hopper-big-s7-v2.hdf5"
  [4M]="$dir/hopper-big-s7-v2.hdf5 $dir/hopper-big-s8-v2.hdf5 $dir/hopper-big-s9-v2.hdf5 $dir/hopper-big-s10-v2.hdf5"
)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
model=data/models/hopper-mixed-rollout.safetensors
measure() { # measure NAME SIZE CMD...: one table row
  local name="$1" size="$2"; shift 2
  if ! /usr/bin/time -f "%e %M" -o "$work/t" "$@" > "$work/log" 2>&1; then
    echo "bench-scaling: $name at $size failed:" >&2; tail -3 "$work/log" >&2; exit 1
  fi
  read -r wall kb < "$work/t"
  printf '| %s | %s | %.1f | %.0f |\n' "$name" "$size" "$wall" "$((kb / 1024))" >> "$out"
}
printf '| command | rows | wall s | peak MB |\n|---|---|---|---|\n' > "$out"
{
  for size in 100k 1M 4M; do
    # shellcheck disable=SC2086
    set -- ${files[$size]}
    measure info "$size" "$bin" info "$@"
    measure "eval h = 50, 500" "$size" "$bin" eval --model "$model" --data "$@" --horizons 50,500 \
      --out "$work/eval" --no-progress
    for algo in rollout sac sl; do
      rm -rf "$work/run"
      measure "train $algo (quick)" "$size" "$bin" train "$algo" --preset quick --data "$@" \
        --out "$work/run" --threads 1 --no-progress
    done
    rm -f "$work/ens.safetensors"
    # the members never trained on these files: calibrated on all their episodes
    measure "ensemble --calibrate-on (2 members, h = 10, 50)" "$size" "$bin" ensemble --out "$work/ens.safetensors" \
      "$model" data/models/hopper-mixed-sac.safetensors --calibrate-on "$@" --calibrate-horizons 10,50
    measure "eval of the 5-member ensemble, h = 50" "$size" "$bin" eval \
      --model data/models/hopper-mixed-ensemble.safetensors --data "$@" --horizons 50 --out "$work/eval" --no-progress
  done
}
