#!/usr/bin/env python3
"""Does a learned model, used as a simulator, call the real falls?

A policy trained inside a model is only as safe as the model's termination: where the
real system falls and the model does not, the policy learns to steer into falls. This
script measures it along the real trajectories of the behaviour policies (the D4RL-like
test files: random, medium, expert and medium-replay episodes the models never trained
on), as a simulator is used in branched-rollout model-based RL: from a real state, k
steps with the recorded actions, the model stepping its own state (``ModelStepper``: no
hedge, no reset), the Gymnasium v5 health rule (``rlsysid.Task``) on every predicted
transition.

- **Fall windows**: each episode that ends in a real fall at state index T (the state
  after its last row) gives one window per k, starting at row T − k. The fall is *called*
  when the first predicted termination lies within ±3 steps of T (past T the last recorded
  action is held: the real episode ends at its fall); a termination before T − 3 is an
  early false fall; none is a miss.
- **Healthy windows**: windows of k steps that end at least 4 steps before the episode's
  end (every k-th start), where the real system stays healthy: any predicted termination
  there is a false fall.
- **Recall** = called / fall windows; **false-fall rate** = healthy windows with a
  predicted termination / healthy windows; **precision** = called / (called + every false
  fall, early ones included).

The ensemble is scored two ways: its prediction (the members' mean state, as ``rlsysid
eval`` scores it) judged by the health rule, and MOReL's pessimistic halt, where the
episode ends as soon as any member's state is unhealthy. The paper's SAC-trained models
read a window of 10 past rows, which the one-step simulator interface does not hold: they
are left out here, and the note says so.

    .venv-py/bin/python lab/experiments/fall_calls.py --out docs/results/offline/fall-calls

Needs the rlsysid wheel and h5py (``.venv-py``: ``bash scripts/python-test.sh`` builds and
installs it). Seconds per system.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import h5py
import numpy as np

import rlsysid

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the episodes of a file, their levels)

HORIZONS = (5, 10, 25, 50)  # 5: the offline learner's branched rollouts
TOLERANCE = 3
SYSTEMS = ("hopper", "walker2d", "halfcheetah")
LEVELS = ("random", "medium-replay", "medium", "expert")


def episodes(path):
    """Each episode's (qpos (T, nq), qvel (T, nv), actions (T, na), fell, level): the rows
    of infos/ (the state before each row, as stored: float64) and whether its last row is
    a terminal one (a real fall)."""
    with h5py.File(path, "r") as f:
        q, v, a = f["infos/qpos"][:], f["infos/qvel"][:], f["actions"][:]
        term, tout = f["terminals"][:], f["timeouts"][:]
        bounds = dl.episode_bounds(term, tout)
        levels = dl.episode_levels(f) or ["policy"] * len(bounds)  # one policy's episodes
    return [(q[s:e], v[s:e], a[s:e], bool(term[e - 1]), lv)
            for (s, e), lv in zip(bounds, levels)]


class Simulator:
    """One or more window-1 models stepped side by side from the same states."""

    def __init__(self, models, task):
        self.models, self.task = models, task

    def first_terminations(self, q0, v0, actions, pessimistic=False):
        """For N starts (q0 (N, nq), v0 (N, nv)) and actions (N, k, na): the step index
        (1..k) of each start's first predicted termination, or 0 for none."""
        n, k, _ = actions.shape
        steppers = [rlsysid.ModelStepper(m, n) for m in self.models]
        for s in steppers:
            s.set_state(q0.astype(np.float32), v0.astype(np.float32))
        first = np.zeros(n, dtype=np.int64)
        qb = q0.astype(np.float64)
        for j in range(k):
            a = actions[:, j].astype(np.float32)
            states, dones = [], []
            for s in steppers:
                _, _, done = s.step(a)
                states.append(s.state())
                dones.append(np.asarray(done))
            qa = np.mean([st[0] for st in states], axis=0)
            va = np.mean([st[1] for st in states], axis=0)
            if pessimistic:
                done = np.any(dones, axis=0)
            elif len(steppers) == 1:
                done = dones[0]
            else:
                _, done, _ = self.task.score(qb, qa, va, a)
            new = (first == 0) & np.asarray(done, dtype=bool)
            first[new] = j + 1
            qb = qa
        return first


def measure(sim, eps, k, pessimistic=False):
    fall = [(q, v, a) for q, v, a, fell, _ in eps if fell and len(a) >= k]
    healthy = []
    for q, v, a, _, _ in eps:
        for s in range(0, len(a) - k - TOLERANCE, k):
            healthy.append((q[s], v[s], a[s:s + k]))
    res = {"k": k, "fall_windows": len(fall), "healthy_windows": len(healthy)}
    called = early = 0
    if fall:
        q0 = np.stack([q[len(a) - k] for q, v, a in fall])
        v0 = np.stack([v[len(a) - k] for q, v, a in fall])
        # the recorded actions, then the last one held for TOLERANCE more steps: the real
        # episode ends at its fall, and a model that falls a step or three late still calls it
        acts = np.stack([np.concatenate([a[len(a) - k:], np.repeat(a[-1:], TOLERANCE, axis=0)]) for q, v, a in fall])
        first = sim.first_terminations(q0, v0, acts, pessimistic)
        # the real fall is the state after the window's last recorded step, step k
        called = int(np.sum((first > 0) & (np.abs(first - k) <= TOLERANCE)))
        early = int(np.sum((first > 0) & (first < k - TOLERANCE)))
    false_healthy = 0
    if healthy:
        first = sim.first_terminations(
            np.stack([h[0] for h in healthy]), np.stack([h[1] for h in healthy]),
            np.stack([h[2] for h in healthy]), pessimistic)
        false_healthy = int(np.sum(first > 0))
    res.update(called=called, early_false=early, healthy_false=false_healthy,
               recall=called / len(fall) if fall else None,
               false_fall_rate=false_healthy / len(healthy) if healthy else None,
               precision=called / (called + early + false_healthy) if called + early + false_healthy else None)
    return res


def fmt(x, pct=True):
    return "–" if x is None else (f"{100 * x:.0f} %" if pct else str(x))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="folder for fall-calls.json and README.md")
    ap.add_argument("--systems", default=",".join(SYSTEMS))
    ap.add_argument("--data", help="real episodes to measure along (a D4RL v2 file of one system, e.g. "
                    "lab/offline/evaluate.py --record's), instead of data/<env>-mixed-test-v2.hdf5")
    ap.add_argument("--model", action="append", default=[], metavar="NAME=PATH",
                    help="measure this model file (one system's: give --systems ENV) instead of the shipped "
                         "rollout model and ensemble; an ensemble gives its mean-state and any-member rows")
    args = ap.parse_args()
    if (args.model or args.data) and "," in args.systems:
        ap.error("--model and --data need one system: --systems ENV")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    rows, by_level, t0 = [], [], time.process_time()
    for env in args.systems.split(","):
        data = args.data or os.path.join(root, "data", f"{env}-mixed-test-v2.hdf5")
        eps = episodes(data)
        files = [kv.split("=", 1) for kv in args.model] or [
            ("rollout", os.path.join(root, "data", "models", f"{env}-mixed-rollout.safetensors")),
            ("ensemble", os.path.join(root, "data", "models", f"{env}-mixed-ensemble.safetensors"))]
        kinds, task = [], None
        for name, path in files:
            m = rlsysid.load(path)
            task = task or rlsysid.Task(m.env)
            members = getattr(m, "members", None)
            if members is None:
                kinds.append((name, Simulator([m], task), False))
            else:
                kinds += [(f"{name} (mean state)", Simulator(members, task), False),
                          (f"{name} (any member: MOReL halt)", Simulator(members, task), True)]
        n_fall = sum(1 for e in eps if e[3])
        for name, sim, pess in kinds:
            for k in HORIZONS:
                r = measure(sim, eps, k, pess)
                r.update(env=env, model=name, episodes=len(eps), real_falls=n_fall, level="all",
                         terminate_when_unhealthy=task.terminate_when_unhealthy)
                rows.append(r)
                print(json.dumps(r), flush=True)
                for lv in sorted({e[4] for e in eps}):
                    mine = [e for e in eps if e[4] == lv]
                    r = measure(sim, mine, k, pess)
                    r.update(env=env, model=name, episodes=len(mine), level=lv,
                             real_falls=sum(1 for e in mine if e[3]))
                    by_level.append(r)
    cpu = time.process_time() - t0
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "fall-calls.json"), "w") as f:
        json.dump({"tolerance_steps": TOLERANCE, "horizons": HORIZONS, "cpu_s": cpu, "rows": rows,
                   "by_level": by_level}, f, indent=1)
    lines = [
        "# Does the model call the real falls? (generated by lab/experiments/fall_calls.py)",
        "",
        f"Real trajectories: the D4RL-like test files (`data/<env>-mixed-test-v2.hdf5`, behaviour "
        f"policies random, medium, expert and medium-replay; never trained on). From a real state, "
        f"k steps with the recorded actions, the model stepping its own state (no hedge), the "
        f"Gymnasium v5 health rule on every predicted transition. A fall is called when the first "
        f"predicted termination is within ±{TOLERANCE} steps of the real one; healthy windows end at "
        f"least {TOLERANCE + 1} steps before the episode's end. Goal (offline-control work): "
        f"recall ≥ 90 %, false falls ≤ 10 %. CPU {cpu:.0f} s for all rows.",
        "",
        *([f"Real trajectories measured here instead: `{os.path.relpath(os.path.abspath(args.data), root)}`.", ""]
          if args.data else []),
        *([f"Models: " + "; ".join(f"**{n}** `{os.path.relpath(os.path.abspath(p), root)}`" for n, p in
                                   (kv.split("=", 1) for kv in args.model)) + ".", ""] if args.model else []),
        "| system | model | k | fall windows | recall | early false falls | healthy windows | false-fall rate | precision |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['env']} | {r['model']} | {r['k']} | {r['fall_windows']} | {fmt(r['recall'])} | "
            f"{r['early_false']} | {r['healthy_windows']} | {fmt(r['false_fall_rate'])} | {fmt(r['precision'])} |")
    has_levels = any(b["level"] in LEVELS for b in by_level)
    if has_levels:
        lines += ["", "By behaviour level (recall / false-fall rate; windows in brackets):", "",
                  "| system | model | k | " + " | ".join(LEVELS) + " |", "|---|---|---|" + "---|" * len(LEVELS)]
    for r in rows:
        if r["fall_windows"] == 0 or not has_levels:
            continue
        cells = []
        for lv in LEVELS:
            m = [b for b in by_level if (b["env"], b["model"], b["k"], b["level"]) == (r["env"], r["model"], r["k"], lv)]
            cells.append("–" if not m else f"{fmt(m[0]['recall'])} ({m[0]['fall_windows']}) / "
                         f"{fmt(m[0]['false_fall_rate'])} ({m[0]['healthy_windows']})")
        lines.append(f"| {r['env']} | {r['model']} | {r['k']} | " + " | ".join(cells) + " |")
    lines += ["", "HalfCheetah never terminates (`terminate_when_unhealthy` has no health rule there): "
              "its rows count false falls only, of which there can be none.",
              "", "The paper's SAC-trained models (window 10) are not measured: the one-step simulator "
              "interface (`ModelStepper`, `LearnedEnv`) steps window-1 models only.", "",
              "Command: `.venv-py/bin/python lab/experiments/fall_calls.py " + " ".join(
                  a if " " not in a else f'"{a}"' for a in sys.argv[1:]) + "`"]
    with open(os.path.join(args.out, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
