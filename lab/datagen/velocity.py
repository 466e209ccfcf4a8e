#!/usr/bin/env python3
"""How well do the recorded velocities explain the position changes? (data/README.md)

For each variable j, over consecutive rows of the same episode, fits
qpos[t+1, j] - qpos[t, j] = slope * qvel[t(+1), j] + c and prints the slope and the
correlation against qvel[t] and against qvel[t+1] (the ideal slope is dt), plus the
lag-1 autocorrelation of qvel (near -1 when a velocity flips sign every step, i.e. a
controller chattering at the control rate). ``--by`` splits the rows by a per-row code
(``infos/level`` or ``infos/episode_policy``).

``--substeps ENV`` instead checks the recording against the simulator itself: it steps
the env's MuJoCo model substep by substep under uniform random actions and reports
max |dq - h * sum(v_substep)| (exact for MuJoCo's semi-implicit Euler; RK4 envs differ)
and how much a joint velocity changes inside one env step compared with its spread.

    .venv-datagen/bin/python lab/datagen/velocity.py data/walker2d-train-v2.hdf5 --by infos/episode_policy
    .venv-datagen/bin/python lab/datagen/velocity.py --substeps Walker2d-v5
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the position names)


def fit(x, y):
    if x.size < 3 or x.std() == 0:
        return float("nan"), float("nan")
    return float(np.polyfit(x, y, 1)[0]), float(np.corrcoef(x, y)[0, 1])


def analyse(qpos, qvel, ends, codes=None, names=None):
    """Per-variable slope/correlation rows (dicts), for all rows or per code."""
    ok = ~ends[:-1]
    out = []
    groups = [("all", ok)]
    if codes is not None:
        groups += [(int(c), ok & (codes[:-1] == c)) for c in np.unique(codes)]
    for g, m in groups:
        d = (qpos[1:] - qpos[:-1])[m]
        v0, v1 = qvel[:-1][m], qvel[1:][m]
        for j in range(qpos.shape[1]):
            s0, r0 = fit(v0[:, j], d[:, j])
            s1, r1 = fit(v1[:, j], d[:, j])
            ac = fit(v0[:, j], v1[:, j])[1]
            out.append({"group": g, "var": names[j] if names else j, "rows": int(m.sum()),
                        "slope_vt": round(s0, 5), "corr_vt": round(r0, 3),
                        "slope_vt1": round(s1, 5), "corr_vt1": round(r1, 3),
                        "qvel_lag1_corr": round(ac, 3)})
    return out


def substeps(env_id, steps=300, seed=0):
    import gymnasium as gym
    import mujoco

    env = gym.make(env_id)
    u = env.unwrapped
    env.reset(seed=seed)
    m, d = u.model, u.data
    rng = np.random.default_rng(seed)
    errs, vs = [], []
    for _ in range(steps):
        d.ctrl[:] = rng.uniform(-1, 1, m.nu)
        q0, vsub = d.qpos.copy(), []
        for _ in range(u.frame_skip):
            mujoco.mj_step(m, d)
            vsub.append(d.qvel.copy())
        vsub = np.array(vsub)
        errs.append(float(np.abs((d.qpos - q0) - m.opt.timestep * vsub.sum(0)).max()))
        vs.append(vsub[:, 3:])
    vs = np.array(vs)
    integ = {0: "Euler", 1: "RK4", 2: "implicit", 3: "implicitfast"}[int(m.opt.integrator)]
    return {"env": env_id, "timestep": m.opt.timestep, "frame_skip": u.frame_skip,
            "integrator": integ, "max_abs_dq_minus_h_sum_v": max(errs),
            "joint_vel_change_within_step_mean": float(np.mean(vs.max(1) - vs.min(1))),
            "joint_vel_std": float(vs.std())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--by", help="per-row code dataset to split by")
    ap.add_argument("--substeps", help="env id: check dq against the substep velocities")
    args = ap.parse_args(argv)
    if args.substeps:
        print(json.dumps(substeps(args.substeps)))
    import h5py

    for p in args.files:
        with h5py.File(p, "r") as f:
            qpos, qvel = f["infos/qpos"][()], f["infos/qvel"][()]
            ends = f["terminals"][()] | f["timeouts"][()]
            codes = f[args.by][()] if args.by and args.by in f else None
            env, dt = f.attrs["env_name"], float(f.attrs["dt"])
        e = dl.ENVS_BY_NAME.get(env)
        for r in analyse(qpos, qvel, ends, codes, list(e.qpos_names) if e else None):
            print(json.dumps({"file": p, "dt": dt, **r}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
