#!/usr/bin/env python3
"""Read D4RL v2 files back with h5py and check them; print per-file stats as JSON lines.

    python lab/datagen/verify.py data/*-v2.hdf5

Checks (independent of generate.py's code): the exact key set and dtypes/shapes,
episodes split on terminals | timeouts (never both on one row, last row ends an
episode), next_observations[t] == observations[t+1] inside episodes, and the
consistency (docs/method.md §1.1) observations[t] == qpos[1:] ++ clip(qvel, ±10) (Hopper/Walker2d) or
qpos[1:] ++ qvel (HalfCheetah) to 1e-5 for every row. Exits non-zero on failure.
"""
import json
import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the systems' dimensions)

REQUIRED = {"observations": np.float32, "actions": np.float32, "rewards": np.float32,
            "terminals": np.bool_, "timeouts": np.bool_, "next_observations": np.float32,
            "infos/qpos": np.float64, "infos/qvel": np.float64,
            "infos/action_log_probs": np.float64}


def check(path):
    with h5py.File(path, "r") as f:
        env = f.attrs["env_name"]
        e = dl.ENVS_BY_NAME[env]
        obs_d, act_d, nq = e.obs_dim, e.act_dim, e.nq
        d = {}
        for k, dt in REQUIRED.items():
            assert k in f, f"{path}: missing {k}"
            assert f[k].dtype == dt, f"{path}: {k} dtype {f[k].dtype} != {dt}"
            d[k] = f[k][()]
        attrs = dict(f.attrs)
    n = d["observations"].shape[0]
    assert d["observations"].shape == (n, obs_d) and d["next_observations"].shape == (n, obs_d)
    assert d["actions"].shape == (n, act_d)
    assert d["infos/qpos"].shape == (n, nq) and d["infos/qvel"].shape == (n, nq)
    for k in ("rewards", "terminals", "timeouts", "infos/action_log_probs"):
        assert d[k].shape == (n,), k
    term, tout = d["terminals"], d["timeouts"]
    assert not np.any(term & tout), "terminal and timeout on one row"
    ends = term | tout
    assert ends[-1], "last row does not end an episode"
    v = d["infos/qvel"]
    if e.clip_qvel:
        v = np.clip(v, -10, 10)
    rebuilt = np.concatenate([d["infos/qpos"][:, 1:], v], axis=1)
    err = float(np.abs(d["observations"] - rebuilt).max())
    assert err <= 1e-5, f"consistency error {err}"
    inside = ~ends[:-1]
    assert np.array_equal(d["next_observations"][:-1][inside], d["observations"][1:][inside])
    assert np.all(np.abs(d["actions"]) <= 1.0)
    L = np.diff(np.concatenate([[-1], np.flatnonzero(ends)]))
    return {"file": path, "env": env, "seed": int(attrs["seed"]), "dt": float(attrs["dt"]),
            "frame_skip": int(attrs["frame_skip"]),
            "terminate_when_unhealthy": bool(attrs["terminate_when_unhealthy"]),
            "episodes": int(L.size), "steps": int(n), "terminal_eps": int(term.sum()),
            "timeout_eps": int(tout.sum()), "len_min": int(L.min()),
            "len_median": float(np.median(L)), "len_max": int(L.max()),
            "ge100": int((L >= 100).sum()), "ge500": int((L >= 500).sum()),
            "steps_in_ge100": int(L[L >= 100].sum()), "steps_in_ge500": int(L[L >= 500].sum()),
            "max_consistency_err": err}


if __name__ == "__main__":
    bad = 0
    for p in sys.argv[1:]:
        try:
            print(json.dumps(check(p)))
        except AssertionError as e:
            bad += 1
            print(json.dumps({"file": p, "error": str(e)}))
    sys.exit(1 if bad else 0)
