#!/usr/bin/env python3
"""Every actor a run's model scored, played in real MuJoCo on the development reset seeds
20000 … 20009, and what each rule of keeping one would have handed out.

`selection.py` evaluates only the actors the rules pick (with the model estimate and the
uncertainty check of evaluate.py, minutes each); this plays every `scored/update-N` actor
of runs trained with `--keep-scored` (deterministic actions, the numpy runner
lab/datagen/policy_np.py, seconds each), so that a rule, a training setting or a seed that
falls can be read off on seeds nothing is evaluated on. The rules, from DIR/metrics.jsonl:
- penalised: the ensemble mean's return less λ Σ u (`--select penalised`, the default);
- worst-member: the lowest of the members' own returns (`--select worst-member`);
- members-mean: the mean of the members' own returns (each member a plausible dynamics);
- last: the final update.

    .venv-torch/bin/python lab/offline/scored_dev.py --out docs/results/offline/scored-dev/walker2d.json runs/offline/rlsysid/rule-walker2d-s{8,9}
    .venv-torch/bin/python lab/offline/scored_dev.py --table docs/results/offline/scored-dev
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "lab", "datagen"))
from policy_np import load_policy  # noqa: E402
sys.path.insert(0, HERE)
from evaluate import real_episodes  # noqa: E402  (the same real episodes as the evaluation)

KEYS = {"Hopper": "hopper", "Walker2d": "walker2d", "HalfCheetah": "halfcheetah"}
RULES = ("penalised", "worst-member", "members-mean", "last")
SEEDS = range(20000, 20010)


def real_return(env_key, policy_path):
    """(mean, std, mean length) of the deterministic real episodes on SEEDS, as
    evaluate.py plays them."""
    ev, _ = real_episodes(env_key, load_policy(policy_path), len(SEEDS), SEEDS.start)
    return ev["return_mean"], ev["return_std"], ev["length_mean"]


def score(m, rule):
    s = m["model"]
    if rule == "penalised":
        return s["penalised"]
    if rule == "worst-member":
        return s.get("worst_member", s["ret"])
    if rule == "members-mean":
        return float(np.mean(s["members"])) if s.get("members") else s["ret"]
    return m["update"]


def table(folder):
    """DIR/README.md from every JSON record in DIR: each run's picks, then the means."""
    runs = []
    for f in sorted(glob.glob(os.path.join(folder, "*.json"))):
        runs += json.load(open(f))["runs"]
    runs.sort(key=lambda r: (r["env"], r["model"], r["terminate"], r["seed"]))
    lines = [
        "# Every scored actor on the development seeds, and the rules of keeping one",
        "",
        "Runs of `rlsysid offline --keep-scored` (the system's shipped ensemble and α, 20 000 updates, "
        "training seeds that no evaluation-seed record uses); every actor the model scored (every 2 000 "
        "updates) played in real MuJoCo on the development reset seeds 20000 … 20009 (deterministic, the "
        "numpy runner), and the real return of the actor each rule keeps: **penalised** (the ensemble "
        "mean's return less λ Σ u), **worst-member** (the lowest member's own return), **members-mean** "
        "(the mean of the members' own returns), **last**. A return under about 3 000 on Walker2d is a "
        "policy that falls. `terminate`: `--terminate` of the run. Made by `lab/offline/scored_dev.py "
        "--table`.",
        "",
        "| system | model | terminate | seed | " + " | ".join(RULES) + " | every scored actor (updates 2 000, 4 000, …) |",
        "|---|---|---|---|" + "---|" * len(RULES) + "---|",
    ]
    for r in runs:
        cells = [f"{r['picks'][k]['real_mean']:.0f} ({r['picks'][k]['update'] // 1000}k)" for k in RULES]
        lines.append(f"| {r['env']} | {os.path.basename(r['model'])} | {r['terminate']} | {r['seed']} | "
                     + " | ".join(cells) + " | "
                     + " ".join(f"{a['real_mean']:.0f}" for a in r["actors"]) + " |")
    lines += ["", "| system | model | terminate | runs | " + " | ".join(f"{k}: mean (lowest)" for k in RULES) + " |",
              "|---|---|---|---|" + "---|" * len(RULES)]
    groups = {}
    for r in runs:
        groups.setdefault((r["env"], os.path.basename(r["model"]), r["terminate"]), []).append(r)
    for (env, model, term), rs in groups.items():
        cells = []
        for k in RULES:
            x = [r["picks"][k]["real_mean"] for r in rs]
            cells.append(f"{np.mean(x):.0f} ({min(x):.0f})")
        lines.append(f"| {env} | {model} | {term} | {len(rs)} | " + " | ".join(cells) + " |")
    with open(os.path.join(folder, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="JSON file for every actor's real return and the rules' picks")
    ap.add_argument("--table", metavar="DIR", help="write DIR/README.md from the JSON records in DIR (no runs)")
    ap.add_argument("runs", nargs="*", help="`rlsysid offline --keep-scored` run folders")
    args = ap.parse_args()
    if args.table:
        return table(args.table)
    if not args.out or not args.runs:
        ap.error("give --out FILE and run folders, or --table DIR")
    t0 = time.process_time()
    out = {"seeds": [SEEDS.start, SEEDS.stop - 1], "rules": RULES, "runs": []}
    for run in args.runs:
        cfg = json.load(open(os.path.join(run, "config.json")))
        metrics = [json.loads(line) for line in open(os.path.join(run, "metrics.jsonl")) if line.strip()]
        env = KEYS[cfg["env"]]
        actors = []
        for m in metrics:
            p = os.path.join(run, "scored", f"update-{m['update']}.safetensors")
            if not os.path.exists(p):
                continue
            mean, std, length = real_return(env, p)
            actors.append({"update": m["update"], "model": m["model"], "real_mean": mean, "real_std": std, "real_len": length})
        picks = {}
        for rule in RULES:
            best = None
            for a in actors:  # the first maximum, as the learner keeps it
                if best is None or score(a, rule) > score(best, rule):
                    best = a
            picks[rule] = {"update": best["update"], "real_mean": best["real_mean"], "score": score(best, rule)}
        row = {"run": os.path.relpath(run, ROOT), "env": cfg["env"], "seed": cfg["settings"]["seed"],
               "model": cfg["inputs"]["model"]["path"],
               "terminate": cfg["settings"].get("terminate", "sampled"), "alpha": cfg["settings"]["alpha"],
               "actors": actors, "picks": picks}
        out["runs"].append(row)
        print(f"{row['run']}: " + ", ".join(f"{r} {p['real_mean']:.0f} (update {p['update']})" for r, p in picks.items())
              + " | every actor: " + " ".join(f"{a['real_mean']:.0f}" for a in actors), flush=True)
    out["cpu_s"] = time.process_time() - t0
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
