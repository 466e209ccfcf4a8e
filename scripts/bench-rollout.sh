#!/usr/bin/env bash
# The rollout benchmark of the core crate: one 1000-step episode at h = 50 and h = 500 with
# the paper's network (6 × 512 Mish, w = 20, Hopper dimensions), natively, in wasm (Node)
# and, where a PyTorch venv exists (.venv-torch, made by lab/pytorch/setup.sh), the PyTorch reference
# of the same batched rollout, all in one run; then wasm in headless Chromium (where Chromium
# and tests/browser's npm packages are installed: bash scripts/setup.sh browser), and the
# shipped Hopper models (3 × 128) on the playground's episode natively, in Node and in
# Chromium; in Node and Chromium with both of the npm package's modules (simd128 and, where
# the engine runs it, relaxed SIMD: scripts/build-pkg.sh). Prints medians and the ratios.
#   bash scripts/bench-rollout.sh [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
reps="${1:-15}"
bash scripts/setup.sh wasm >/dev/null
cargo build -q --release -p rlsysid-tests --bin bench-rollout
bash scripts/build-pkg.sh
out=$(mktemp)
# native and PyTorch on 1 and 2 threads, alternating; wasm has one thread (as the playground)
for t in 1 2; do
  RAYON_NUM_THREADS=$t ./target/release/bench-rollout "$reps" | tee -a "$out"
  if [ -x .venv-torch/bin/python ]; then
    TORCH_THREADS=$t .venv-torch/bin/python lab/pytorch/bench_rollout.py "$reps" | tee -a "$out"
  fi
done
# Node 20 runs relaxed SIMD only with this flag (later versions by default)
relaxed=()
if node --experimental-wasm-relaxed-simd -e 0 2>/dev/null; then relaxed=(--experimental-wasm-relaxed-simd); fi
node "${relaxed[@]}" tests/node/bench.mjs "$reps" | tee -a "$out"
if [ -x "${CHROMIUM:-/usr/bin/chromium}" ] && [ -d tests/browser/node_modules/playwright-core ]; then
  node tests/browser/bench-rollout.mjs "$reps" | tee -a "$out"
fi
# the shipped models natively, one thread (the playground's own timing example)
RAYON_NUM_THREADS=1 cargo run -q --release -p rlsysid-web --no-default-features --example bench_rollout \
  | tee /dev/stderr | python3 -c '
import json, re, sys
for l in sys.stdin:
    m = re.match(r"native rollout\s+(SAC|SL)\s+h =\s*(\d+): best\s+([\d.]+) ms, median\s+([\d.]+) ms", l)
    if m:
        print(json.dumps({"runner": "native", "model": "hopper-" + m[1].lower(), "horizon": int(m[2]),
                          "threads": "1", "median_ms": float(m[4]), "min_ms": float(m[3])}))
' >> "$out"
python3 - "$out" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
# wasm rows name their module: wasm-node/simd128, wasm-chromium/relaxed, ...
runner = lambda r: r["runner"] + ("/" + r["wasm"] if "wasm" in r else "")
for h in (50, 500):
    m = {(runner(r), str(r.get("threads", "1"))): r["median_ms"] for r in rows if r["horizon"] == h and "model" not in r}
    line = f"h={h}: " + ", ".join(f"{k}/{t}t {v:.1f} ms" for (k, t), v in m.items())
    for t in ("1", "2"):
        if ("pytorch", t) in m and ("native", t) in m:
            line += f"; native/pytorch {t}t {m[('native', t)] / m[('pytorch', t)]:.2f}"
    for k, _ in list(m):
        if k.startswith("wasm") and ("native", "1") in m:
            line += f"; {k}/native 1t {m[(k, '1')] / m[('native', '1')]:.2f}"
    print(line)
for name in ("hopper-sac", "hopper-sl"):
    for h in (50, 500):
        m = {runner(r): r["median_ms"] for r in rows if r.get("model") == name and r["horizon"] == h}
        if "native" not in m:
            continue
        line = f"{name} h={h}: " + ", ".join(f"{k} {v:.1f} ms" for k, v in m.items())
        for k in m:
            if k.startswith("wasm"):
                line += f"; {k}/native {m[k] / m['native']:.2f}"
        print(line)
PY
