"""Writes a copy of an rlsysid model whose network always predicts Δqpos = 0, i.e. the
`hold` predictor as a model file, so that `rlsysid eval` scores hold with the Rust rollout
engine and metric; forward_models.py's hold row must agree with it (same scaler: the
model's scalers are fitted on the training episodes the model was trained on).

    .venv-torch/bin/python lab/pytorch/hold_model.py data/models/hopper-sl.safetensors runs/reference/hold.safetensors

The μ head's weights are set to 0 and its bias to atanh(u0), u0 the output that the
model's Δ range maps to Δ = 0 (shared/src/model/features.rs::DeltaRange::to_unit); the
deterministic output is tanh(μ).
"""

import json
import sys

import numpy as np
from safetensors.numpy import load_file, save_file


def main(src, dst):
    with open(src, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        meta = json.loads(f.read(n))["__metadata__"]
    model = json.loads(meta["rlsysid"])
    lo = np.array(model["delta"]["lo"], np.float64)
    hi = np.array(model["delta"]["hi"], np.float64)
    u0 = 2.0 * (0.0 - lo) / (hi - lo) - 1.0
    t = load_file(src)
    t["actor.mu.weight"] = np.zeros_like(t["actor.mu.weight"])
    t["actor.mu.bias"] = np.arctanh(u0).astype(np.float32)
    d = lo + 0.5 * (np.tanh(t["actor.mu.bias"].astype(np.float32)).astype(np.float32) + 1.0) * (hi - lo)
    save_file(t, dst, metadata=meta)
    print(f"wrote {dst}: Δqpos = {np.abs(d).max():.1e} at most per step; scaler qpos min {model['scalers']['qpos']['min']} "
          f"max {model['scalers']['qpos']['max']}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
