"""The policy fixture of the core's tests: deterministic actions of every behaviour policy in
data/policies/ (by the numpy runner policy_np.py, the one the data were generated with) on
observations of its system's bundled test file and on a few far outside it (PPO's clip of
the normalised observation, SAC's saturated tanh).

The core's `Policy` must give these actions to 1e-9 (shared/tests/policy.rs).

    python3 lab/datagen/policy_fixture.py      # needs numpy and h5py (.venv-py or .venv-torch)

writes tests/fixtures/policy-actions.json (≈ 40 KB, a few seconds).
"""

from __future__ import annotations

import json
import os
import sys

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
sys.path.insert(0, HERE)
from policy_np import load_policy  # noqa: E402

SYSTEMS = {"hopper": "hopper-mixed-test-v2.hdf5", "walker2d": "walker2d-mixed-test-v2.hdf5",
           "halfcheetah": "halfcheetah-mixed-test-v2.hdf5"}
LEVELS = ["random", "medium", "expert"]


def main():
    rng = np.random.default_rng(0)
    cases = []
    for env, data in SYSTEMS.items():
        with h5py.File(os.path.join(ROOT, "data", data), "r") as f:
            obs = np.asarray(f["observations"], dtype=np.float64)
        rows = obs[rng.choice(len(obs), size=6, replace=False)]
        # far outside the data: every normalised variable clipped, tanh saturated
        wild = np.stack([np.full(obs.shape[1], 50.0), np.full(obs.shape[1], -50.0)])
        for level in LEVELS:
            name = f"{env}-{level}.safetensors"
            p = load_policy(os.path.join(ROOT, "data", "policies", name))
            for o in np.concatenate([rows, wild]):
                a, _ = p.act(o, deterministic=True)
                cases.append({"policy": name, "obs": o.tolist(), "action": np.asarray(a).tolist()})
    out = os.path.join(ROOT, "tests", "fixtures", "policy-actions.json")
    with open(out, "w") as f:
        json.dump({"generator": "lab/datagen/policy_fixture.py", "cases": cases}, f)
    print(f"wrote {out}: {len(cases)} actions")


if __name__ == "__main__":
    main()
