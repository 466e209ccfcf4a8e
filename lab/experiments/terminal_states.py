#!/usr/bin/env python3
"""A D4RL v2 file with each fall's last transition made trainable: the state the system fell
into appended to its episode as one more row.

Why: a D4RL v2 file stores the simulator state *before* each row (`infos/qpos`,
`infos/qvel`). An episode of T rows gives a forward model T − 1 transitions, so the T-th —
the step *into* the unhealthy state, the fall itself — is never a training pair. Every
target a model sees is a healthy state (on the Hopper file rootz ≥ 0.7001, on Walker2d
≥ 0.8000: exactly the health rule's bounds), and a model trained on them learns that the
system never falls. Used as a simulator it cannot call falls, and a policy trained in it
steers into them (docs/results/offline/fall-calls/).

The fallen state is in the file, in `next_observations` of the terminal row: for Hopper and
Walker2d the observation is qpos[1:] ++ clip(qvel, −10, 10). This script appends it as a
row after each terminal row (the terminal flag moves to the new row), with
- qpos[1:] and qvel from that observation (checked: on every non-terminal row the next
  observation equals the next row's state to 5e-7);
- rootx, which the observation leaves out, advanced by the trapezoid dt·(v₀ + v₁)/2 of the
  two rows' rootx velocities (on the file's other transitions its error is ≤ 0.0015 against
  a mean step of 0.013–0.015; no model here reads rootx, only its change is a target);
- the action and the other per-row fields of the terminal row repeated (a forward model
  reads no action at an episode's last state; its reward is 0).
A fall whose observation has a clipped velocity (|v| = 10: the true state is unknown) is
left as it was; the count is printed. HalfCheetah never terminates and is copied unchanged.

    .venv-torch/bin/python lab/experiments/terminal_states.py data/hopper-mixed-train-v2.hdf5 runs/terminal/hopper-mixed-train-v2.hdf5
"""
from __future__ import annotations

import argparse
import json
import os

import h5py
import numpy as np

CLIP = 10.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    args = ap.parse_args()
    with h5py.File(args.src, "r") as f:
        data = {}
        f.visititems(lambda n, o: data.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        attrs = dict(f.attrs)
        ds_attrs = {n: dict(f[n].attrs) for n in data}
    q, v = data["infos/qpos"], data["infos/qvel"]
    nq, nv = q.shape[1], v.shape[1]
    obs, nxt = data["observations"], data["next_observations"]
    if obs.shape[1] != nq - 1 + nv:
        raise SystemExit(f"{args.src}: observations have {obs.shape[1]} columns, not qpos[1:] ++ qvel ({nq - 1 + nv})")
    gap = max(np.abs(obs[:, : nq - 1] - q[:, 1:]).max(), np.abs(obs[:, nq - 1:] - np.clip(v, -CLIP, CLIP)).max())
    if gap > 1e-4:
        raise SystemExit(f"{args.src}: observations are not qpos[1:] ++ clip(qvel) (gap {gap:.2g})")
    dt = float(attrs["dt"])
    term = data["terminals"].astype(bool)
    rows = len(term)
    order, extra_q, extra_v, clipped = [], [], [], 0
    for t in range(rows):
        order.append(t)
        if not term[t]:
            continue
        v1 = nxt[t, nq - 1:].astype(np.float64)
        if np.any(np.abs(v1) >= CLIP - 1e-6):
            clipped += 1
            continue
        q1 = np.concatenate([[q[t, 0] + dt * (v[t, 0] + v1[0]) / 2], nxt[t, : nq - 1]])
        order.append(-(len(extra_q) + 1))  # a new row: index into the extras
        extra_q.append(q1)
        extra_v.append(v1)
    # every output row's source row: a new row repeats the terminal row before it
    src, last = [], 0
    for i in order:
        last = i if i >= 0 else last
        src.append(last)
    src = np.array(src)
    out = {name: (arr if arr.ndim == 0 or len(arr) != rows else arr[src].copy()) for name, arr in data.items()}
    is_new = np.array([i < 0 for i in order])
    eq, ev = np.array(extra_q), np.array(extra_v)
    if len(eq):
        out["infos/qpos"][is_new] = eq
        out["infos/qvel"][is_new] = ev
        out["observations"][is_new] = np.concatenate([eq[:, 1:], np.clip(ev, -CLIP, CLIP)], 1).astype(obs.dtype)
        out["rewards"][is_new] = 0.0
        prev_of_new = np.where(is_new)[0] - 1
        out["terminals"][prev_of_new] = False  # the flag moves to the fallen state's row
    os.makedirs(os.path.dirname(os.path.abspath(args.dst)), exist_ok=True)
    tmp = args.dst + ".tmp"
    with h5py.File(tmp, "w") as g:
        for k, val in attrs.items():
            g.attrs[k] = val
        g.attrs["note"] = str(attrs.get("note", "")) + (
            f" Terminal states appended by lab/experiments/terminal_states.py: {len(eq)} falls get their fallen "
            f"state as one more row, {clipped} with a clipped velocity left as they were.")
        g.attrs["n_steps"] = len(order)
        for name, arr in out.items():
            d = g.create_dataset(name, data=arr)
            for k, val in ds_attrs[name].items():
                d.attrs[k] = val
    os.replace(tmp, args.dst)
    print(json.dumps({"src": args.src, "dst": args.dst, "rows": rows, "falls": int(term.sum()),
                      "appended": len(eq), "left_clipped": clipped}))


if __name__ == "__main__":
    main()
