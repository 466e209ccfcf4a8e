"""PyTorch reference for the rollout benchmark: the same batched h-step rollout of the
same model and episode that `bench-rollout` (native) and `tests/node/bench.mjs` (wasm) time.

Reads target/bench-rollout/{paper-model,episode-1000}.safetensors with the `safetensors`
package (so it also shows that those files load in PyTorch), re-implements the window,
scaling and integration in numpy/torch, checks its predictions against ours to 1e-3, and
prints one JSON line per horizon with the median of REPS runs.

    .venv-torch/bin/python lab/pytorch/bench_rollout.py [REPS]
"""
import json, sys, time
from pathlib import Path

import numpy as np
import torch
from safetensors import safe_open

root = Path(__file__).resolve().parents[2] / "target" / "bench-rollout"
reps = int(sys.argv[1]) if len(sys.argv) > 1 else 15
torch.set_grad_enabled(False)
if "TORCH_THREADS" in __import__("os").environ:
    torch.set_num_threads(int(__import__("os").environ["TORCH_THREADS"]))

with safe_open(root / "paper-model.safetensors", "pt") as f:
    meta = json.loads(f.metadata()["rlsysid"])
    w = {k: f.get_tensor(k) for k in f.keys()}
with safe_open(root / "episode-1000.safetensors", "np") as f:
    qpos = f.get_tensor("episodes.0.qpos").astype(np.float32)
    qvel = f.get_tensor("episodes.0.qvel").astype(np.float32)
    act = f.get_tensor("episodes.0.actions").astype(np.float32)

hidden = len(meta["network"]["hidden"])
layers = [(w[f"actor.trunk.{i}.weight"], w[f"actor.trunk.{i}.bias"]) for i in range(hidden)]
mu_w, mu_b = w["actor.mu.weight"], w["actor.mu.bias"]


def actor(x):
    for W, b in layers:
        x = torch.nn.functional.mish(torch.addmm(b, x, W.t()))
    return torch.tanh(torch.addmm(mu_b, x, mu_w.t()))


sc = meta["scalers"]
lo = -1.0 if sc["qpos"]["range"] == "minus_one_one" else 0.0


def scaler(s):
    mn, mx = np.array(s["min"], np.float32), np.array(s["max"], np.float32)
    span = np.where(mx - mn > 0, mx - mn, 1.0)
    return lambda x: lo + (x - mn) * ((1.0 - lo) / span)


sq, sv, sa = scaler(sc["qpos"]), scaler(sc["qvel"]), scaler(sc["action"])
skip = 0 if meta["layout"]["include_rootx"] else 1
W_, dt = meta["window"], meta["dt"]
dlo, dhi = np.array(meta["delta"]["lo"], np.float32), np.array(meta["delta"]["hi"], np.float32)


def row(q, v, a):
    return np.concatenate([sq(q)[..., skip:], sv(v), sa(a)], axis=-1)


def rollout(h):
    T = qpos.shape[0]
    starts = list(range(0, T - 1, h))
    ends = [min(s + h, T - 1) for s in starts]
    true_rows = row(qpos, qvel, act)
    win = np.stack([true_rows[[max(0, s - W_ + 1 + k) for k in range(W_)]] for s in starts])
    q = qpos[starts].copy()
    out = np.zeros_like(qpos)
    out[0] = qpos[0]
    for k in range(min(h, T - 1)):
        active = [i for i, s in enumerate(starts) if s + k < ends[i]]
        x = torch.from_numpy(win[active].reshape(len(active), -1))
        u = actor(x).numpy()
        d = dlo + 0.5 * (u + 1.0) * (dhi - dlo)
        for b, i in enumerate(active):
            t = starts[i] + k + 1
            q[i] += d[b]
            out[t] = q[i]
            if t < ends[i]:
                win[i, :-1] = win[i, 1:]
                win[i, -1] = row(q[i], d[b] / dt, act[t])
    return out


for h in (50, 500):
    ours = np.fromfile(root / f"native-qpos-h{h}.f32", dtype="<f4").reshape(qpos.shape)
    err = float(np.abs(rollout(h) - ours).max())
    assert err < 1e-3, f"h={h}: PyTorch and rlsysid predictions differ by {err}"
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        rollout(h)
        times.append((time.perf_counter() - t0) * 1e3)
    times.sort()
    print(json.dumps({"runner": "pytorch", "torch": torch.__version__, "threads": torch.get_num_threads(),
                      "horizon": h, "steps": 1000, "reps": reps, "median_ms": round(times[reps // 2], 2),
                      "min_ms": round(times[0], 2), "max_abs_diff_vs_native": err}))
