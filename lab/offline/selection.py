#!/usr/bin/env python3
"""Which of a run's scored actors to hand out: the rules of `rlsysid offline --select`
(and the last actor) compared in real MuJoCo on the development reset seeds 20000 … 20009.

Each run was trained with `--keep-scored` (every actor the model scored is kept as
DIR/scored/update-N.safetensors); for each rule the actor it picks is read off
DIR/metrics.jsonl (penalised: the ensemble mean's return less λ Σ u; worst-member: the
lowest of the members' own returns; last: the final update), and evaluate.py plays it on
the development seeds. Writes docs/results/offline/selection/README.md and the JSON
records beside it.

    .venv-torch/bin/python lab/offline/selection.py runs/offline/rlsysid/rule-*-s3 runs/offline/rlsysid/rule-*-s4
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(ROOT, "docs", "results", "offline", "selection")
RULES = ("penalised", "worst-member", "last")
KEYS = {"Hopper": "hopper", "Walker2d": "walker2d", "HalfCheetah": "halfcheetah"}


def pick(metrics, rule):
    if rule == "last":
        return max(m["update"] for m in metrics)
    key = {"penalised": "penalised", "worst-member": "worst_member"}[rule]
    best = None
    for m in metrics:  # the first maximum, as the learner keeps it
        if best is None or m["model"][key] > best["model"][key]:
            best = m
    return best["update"]


def main():
    rows = []
    for run in sys.argv[1:]:
        cfg = json.load(open(os.path.join(run, "config.json")))
        env = KEYS[cfg["env"]]
        seed = cfg["settings"]["seed"]
        metrics = [json.loads(line) for line in open(os.path.join(run, "metrics.jsonl")) if line.strip()]
        done = {}
        for rule in RULES:
            u = pick(metrics, rule)
            if u not in done:
                method = f"update-{u}"
                subprocess.run([sys.executable, os.path.join(HERE, "evaluate.py"), "--env", env, "--run", run,
                                "--policy", f"scored/update-{u}.safetensors", "--seed-base", "20000",
                                "--method", method, "--out-root", OUT], check=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
                done[u] = json.load(open(os.path.join(OUT, env, f"{method}-s{seed}-dev20000.json")))
            m = next(x for x in metrics if x["update"] == u)["model"]
            rows.append((env, seed, rule, u, done[u]["eval"], m))
    lines = [
        "# Which scored actor to hand out (development reset seeds 20000 … 20009)",
        "",
        "Runs of `rlsysid offline --keep-scored` (the system's shipped ensemble, its α, 20 000 updates, "
        "training seeds 3 and 4, which no other record uses); for each rule, the actor it keeps and that "
        "actor's real return on the development seeds. Made by `lab/offline/selection.py`.",
        "",
        "| system | seed | rule | kept at update | model: mean's return | model: worst member | real return |",
        "|---|---|---|---|---|---|---|",
    ]
    for env, seed, rule, u, e, m in rows:
        lines.append(f"| {env} | {seed} | {rule} | {u:,} | {m['ret']:.0f} | {m.get('worst_member', 0):.0f} | "
                     f"{e['return_mean']:.1f} ± {e['return_std']:.1f} |")
    means = {}
    for env, _, rule, _, e, _ in rows:
        means.setdefault((env, rule), []).append(e["return_mean"])
    lines += ["", "| system | " + " | ".join(RULES) + " |", "|---|" + "---|" * len(RULES)]
    for env in dict.fromkeys(r[0] for r in rows):
        cells = [f"{sum(means[(env, r)]) / len(means[(env, r)]):.0f}" for r in RULES]
        lines.append(f"| {env} (mean over seeds) | " + " | ".join(cells) + " |")
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
