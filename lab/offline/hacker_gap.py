#!/usr/bin/env python3
"""The learned models as simulators, against the real one: each behaviour policy of
data/policies/ (random, medium, expert; deterministic) is run from the same start states —
the first states of the first N episodes of the system's D4RL-like test file — in real
MuJoCo (Gymnasium v5, terminate_when_unhealthy, 1000-step limit) and in each shipped
Markov model (`rlsysid simulate`: the `rollout` model and its ensemble, closed-loop, the
health rule on the predicted state). The hacker gap is (model − real) / real of the mean
return; the lengths say where the model does not call the fall.

    cargo build --release -p rlsysid
    .venv-torch/bin/python lab/offline/hacker_gap.py          # ≈ 20 s on 2 cores (the build aside)

writes docs/results/offline/hacker-gap/{hacker-gap.json,README.md}. No choice here was
made on these numbers: the starts are the test file's first episodes, the policies and
models the shipped ones.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [os.path.join(ROOT, "lab"), os.path.join(ROOT, "lab", "datagen")]
import d4rl_like as dl  # noqa: E402
from policy_np import load_policy  # noqa: E402

LEVELS = ("random", "medium", "expert")
# the real runs the playground's simulator view shows beside the model's, in this order
RECORDED = (*LEVELS, "offline")
MODELS = (("rollout", "{env}-mixed-rollout.safetensors"), ("ensemble", "{env}-mixed-ensemble.safetensors"))


def starts(path, n):
    """(qpos, qvel) float64 at the first row of the first n episodes (rlsysid's order)."""
    import h5py

    with h5py.File(path, "r") as f:
        q, v = f["infos/qpos"][()], f["infos/qvel"][()]
        bounds = [b for b in dl.episode_bounds(f["terminals"][()], f["timeouts"][()]) if b[1] - b[0] >= 2]
    return [(q[a], v[a]) for a, _ in bounds[:n]]


def real_run(env_key, policy, q0, v0, rows=None):
    """(return, length, terminated) of the deterministic policy in MuJoCo from (q0, v0);
    `rows`: a dict of lists the D4RL columns of every step are appended to."""
    import gymnasium as gym

    e = dl.ENVS[env_key]
    env = gym.make(e.gym_id, **e.kwargs)
    env.reset(seed=0)
    env.unwrapped.set_state(q0, v0)
    obs = env.unwrapped._get_obs()
    ret, n = 0.0, 0
    while True:
        a, _ = policy.act(obs, deterministic=True)
        q, v = env.unwrapped.data.qpos.copy(), env.unwrapped.data.qvel.copy()
        nobs, r, term, trunc, _ = env.step(a)
        if rows is not None:
            for k, x in (("observations", obs), ("actions", a), ("rewards", r), ("terminals", term),
                         ("timeouts", trunc and not term), ("next_observations", nobs), ("qpos", q), ("qvel", v),
                         ("logp", 0.0)):
                rows.setdefault(k, []).append(x)
        obs, ret, n = nobs, ret + float(r), n + 1
        if term or trunc:
            return ret, n, bool(term)


def record(env_key, start, out_dir):
    """The three behaviour policies' real runs from `start` as one D4RL v2 file (level
    codes in `infos/level`), for the playground's simulator view: episode 0 random, 1
    medium, 2 expert, and 3 the offline-trained policy data/policies/<env>-offline.safetensors
    where one exists."""
    import h5py

    rows = {}
    levels = [lv for lv in RECORDED if lv in LEVELS
              or os.path.exists(os.path.join(ROOT, "data", "policies", f"{env_key}-{lv}.safetensors"))]
    for code, lv in enumerate(levels):
        before = len(rows.get("rewards", []))
        real_run(env_key, load_policy(os.path.join(ROOT, "data", "policies", f"{env_key}-{lv}.safetensors")),
                 *start, rows)
        rows.setdefault("level", []).extend([code] * (len(rows["rewards"]) - before))
    arrays = dl.d4rl_arrays(rows, "infos/level", "level")
    e = dl.ENVS[env_key]
    path = os.path.join(out_dir, f"{env_key}-behaviour-real.hdf5")
    os.makedirs(out_dir, exist_ok=True)
    with h5py.File(path + ".tmp", "w") as f:
        for k, v in arrays.items():
            f.create_dataset(k, data=v)
        f["infos/level"].attrs["codes"] = json.dumps({lv: i for i, lv in enumerate(levels)})
        f.attrs.update({"env_name": e.name, "env_id": e.gym_id, "dt": e.dt, "terminate_when_unhealthy": True,
                        "note": f"the policies {', '.join(levels)} of data/policies/ (deterministic) in "
                                f"MuJoCo from the first state of {env_key}-mixed-test-v2.hdf5, by lab/offline/hacker_gap.py --record"})
    os.replace(path + ".tmp", path)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", default="hopper,walker2d,halfcheetah")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "rlsysid"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "results", "offline", "hacker-gap"))
    ap.add_argument("--record", metavar="DIR", help="also write each system's real runs from its first start (the "
                    "behaviour policies, then the offline-trained one where it exists) as DIR/<env>-behaviour-real.hdf5 "
                    "(the playground's simulator view)")
    ap.add_argument("--record-only", action="store_true", help="with --record: write those files and nothing else")
    args = ap.parse_args()
    t0 = time.process_time()
    results = {}
    for env_key in args.envs.split(","):
        data = os.path.join(ROOT, "data", f"{env_key}-mixed-test-v2.hdf5")
        s = starts(data, args.episodes)
        if args.record_only:
            if not args.record:
                ap.error("--record-only needs --record DIR")
            print("wrote", record(env_key, s[0], args.record))
            continue
        pols = {lv: os.path.join(ROOT, "data", "policies", f"{env_key}-{lv}.safetensors") for lv in LEVELS}
        res = {lv: {"real": [real_run(env_key, load_policy(p), q, v) for q, v in s]} for lv, p in pols.items()}
        if args.record:
            print("wrote", record(env_key, s[0], args.record))
        for kind, pattern in MODELS:
            model = os.path.join(ROOT, "data", "models", pattern.format(env=env_key))
            with tempfile.TemporaryDirectory() as tmp:
                out = os.path.join(tmp, "sim.json")
                subprocess.run([args.binary, "simulate", "--model", model, "--policy", *pols.values(),
                                "--data", data, "--episodes", str(args.episodes), "--json", out], check=True,
                               stderr=subprocess.DEVNULL)
                sim = json.load(open(out))
            for lv, p in zip(LEVELS, sim["policies"]):
                res[lv][kind] = [(r["return"], r["length"], r["terminated"]) for r in p["episodes"]]
        results[env_key] = res
        print(env_key, {lv: {k: round(float(np.mean([x[0] for x in v])), 1) for k, v in r.items()} for lv, r in res.items()})
    if args.record_only:
        return
    cpu = time.process_time() - t0
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "hacker-gap.json"), "w") as f:
        json.dump({"episodes": args.episodes, "results": results, "cpu_s_python": cpu}, f, indent=1)
    write_readme(args, results)


def stats(runs):
    r = np.array([x[0] for x in runs])
    n = np.array([x[1] for x in runs])
    return r.mean(), r.std(), n.mean()


def write_readme(args, results):
    lines = [
        "# The shipped models as simulators: the behaviour policies' return in the model and in MuJoCo",
        "",
        f"Record of {datetime.date.today().isoformat()}, made by `lab/offline/hacker_gap.py --episodes {args.episodes}` "
        "(regenerate with that command after `cargo build --release -p rlsysid`).",
        "",
        f"Each policy of `data/policies/` (deterministic) from the first states of the first {args.episodes} episodes of the "
        "system's `*-mixed-test-v2.hdf5`: **real** — Gymnasium v5 MuJoCo, `terminate_when_unhealthy`, 1000-step limit; "
        "**rollout**, **ensemble** — `rlsysid simulate` in the shipped `*-mixed-rollout` model and its 5-member ensemble "
        "(closed-loop, the model's own steps without the hedge, the v5 reward and health rule on the predicted state). "
        "Return mean ± std over the starts, mean length in brackets; **gap** = (model − real) / real of the mean return "
        "(the issue's goal: within 15 %).",
        "",
        "| system | policy | real | rollout model | gap | ensemble | gap |",
        "|---|---|---|---|---|---|---|",
    ]
    for env_key, res in results.items():
        for lv in LEVELS:
            rm, rs, rn = stats(res[lv]["real"])
            cells = [f"{rm:.0f} ± {rs:.0f} ({rn:.0f})"]
            for kind, _ in MODELS:
                m, sd, n = stats(res[lv][kind])
                cells += [f"{m:.0f} ± {sd:.0f} ({n:.0f})", f"{100 * (m - rm) / abs(rm):+.0f} %"]
            lines.append(f"| {env_key} | {lv} | " + " | ".join(cells) + " |")
    lines += ["", "Per-episode values: `hacker-gap.json`."]
    with open(os.path.join(args.out, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
