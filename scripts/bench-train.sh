#!/usr/bin/env bash
# The training benchmark: one update of ours (trainer/examples/bench_update.rs) against the
# PyTorch reference (lab/pytorch/bench_update.py) doing the same work, alternating A B A B, on
# 1 and 2 threads, for
#   sac-paper  SAC at the paper's size (w = 20, actor and critics 6 × 512, batch 1024, 64 quantiles)
#   sac-quick  SAC at the quick preset's size (w = 10, 3 × 128, batch 256, 32 quantiles)
#   sl-paper   one supervised step of the paper's actor (6 × 512, batch 1024)
# and prints the median of the runs' medians and the ratio ours / PyTorch per case.
# With --long it also times whole runs' worth of updates: the quick preset's 6 000 and
# 1 000 at the paper's size (2 threads; several minutes).
#
# Needs the PyTorch venv: bash lab/pytorch/setup.sh (makes .venv-torch).
#   bash scripts/bench-train.sh [REPS (default 3)] [--long]
set -euo pipefail
cd "$(dirname "$0")/.."
reps=3
long=0
for a in "$@"; do
  case "$a" in
    --long) long=1 ;;
    *[!0-9]*|'') echo "usage: $0 [REPS] [--long]" >&2; exit 2 ;;
    *) reps="$a" ;;
  esac
done
py=.venv-torch/bin/python
[ -x "$py" ] || { echo "bench-train: no PyTorch venv at .venv-torch: run bash lab/pytorch/setup.sh" >&2; exit 1; }
# PyTorch is fastest with tcmalloc (Debian libtcmalloc-minimal4): use it where present
tc=/usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4
preload=""; [ -f "$tc" ] && preload="$tc"
cargo build -q --release -p rlsysid --example bench_update
ours=./target/release/examples/bench_update
out=$(mktemp)
trap 'rm -f "$out"' EXIT

case_args() {
  case "$1" in
    sac-paper) echo "--algo sac --window 20 --hidden 512,512,512,512,512,512 --batch 1024 --quantiles 64 --iters 11" ;;
    sac-quick) echo "--algo sac --window 10 --hidden 128,128,128 --batch 256 --quantiles 32 --iters 51" ;;
    sl-paper) echo "--algo sl --window 20 --hidden 512,512,512,512,512,512 --batch 1024 --iters 21" ;;
  esac
}

run_pair() { # run_pair CASE LABEL THREADS EXTRA...
  local c="$1" label="$2" t="$3"; shift 3
  # shellcheck disable=SC2046
  $ours $(case_args "$c") --threads "$t" "$@" | sed "s/^{/{\"case\":\"$label\",/" | tee -a "$out"
  # shellcheck disable=SC2046
  LD_PRELOAD="$preload" "$py" lab/pytorch/bench_update.py $(case_args "$c") --threads "$t" "$@" \
    | sed "s/^{/{\"case\":\"$label\",/" | tee -a "$out"
}

for c in sac-paper sac-quick sl-paper; do
  for t in 1 2; do
    for _ in $(seq "$reps"); do run_pair "$c" "$c" "$t"; done
  done
done
if [ "$long" = 1 ]; then
  run_pair sac-quick sac-quick-6000 2 --iters 6000 --warmup 0
  run_pair sac-paper sac-paper-1000 2 --iters 1000 --warmup 0
fi

python3 - "$out" "$long" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
print("\ncase        threads  ours (ms)  PyTorch (ms)  ours/PyTorch   (median of the runs' medians)")
keys = sorted({(r["case"], r["threads"]) for r in rows if r["iters"] < 1000})
for c, t in keys:
    m = {k: statistics.median(r["median_ms"] for r in rows
                              if r["case"] == c and r["threads"] == t and r["runner"] == k and r["iters"] < 1000)
         for k in ("rlsysid", "pytorch")}
    print(f"{c:11s} {t:7d} {m['rlsysid']:10.1f} {m['pytorch']:13.1f} {m['rlsysid'] / m['pytorch']:13.2f}")
if sys.argv[2] == "1":
    for r in rows:
        if r["iters"] >= 1000:
            print(f"whole: {r['runner']} {r['iters']} updates ({r['hidden']}, batch {r['batch']}) on {r['threads']} threads: {r['total_s']:.1f} s")
PY
