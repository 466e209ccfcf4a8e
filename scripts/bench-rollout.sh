#!/usr/bin/env bash
# The rollout benchmark of the core crate: one 1000-step episode at h = 50 and h = 500 with
# the paper's network (6 × 512 Mish, w = 20, Hopper dimensions), natively, in wasm (Node)
# and, where a PyTorch venv exists (.venv-torch, made by scripts/torch/setup.sh), the PyTorch reference
# of the same batched rollout, all in one run. Prints medians and the ratios.
#   bash scripts/bench-rollout.sh [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
reps="${1:-15}"
bash scripts/setup.sh wasm >/dev/null
cargo build -q --release -p rlsysid-tests --bin bench-rollout
wasm-pack --quiet build shared --release --target web --out-dir ../pkg --out-name rlsysid_core
out=$(mktemp)
# rollouts are small matrix products: one thread is fastest (and what the playground uses)
RAYON_NUM_THREADS=1 ./target/release/bench-rollout "$reps" | tee -a "$out"
node tests/node/bench.mjs "$reps" | tee -a "$out"
if [ -x .venv-torch/bin/python ]; then
  .venv-torch/bin/python tests/bench/rollout_torch.py "$reps" | tee -a "$out"
fi
python3 - "$out" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
for h in (50, 500):
    m = {r["runner"]: r["median_ms"] for r in rows if r["horizon"] == h}
    line = f"h={h}: " + ", ".join(f"{k} {v:.1f} ms" for k, v in m.items())
    if "wasm-node" in m: line += f"; wasm/native {m['wasm-node'] / m['native']:.2f}"
    if "pytorch" in m: line += f"; native/pytorch {m['native'] / m['pytorch']:.2f}"
    print(line)
PY
