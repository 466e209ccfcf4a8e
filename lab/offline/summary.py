#!/usr/bin/env python3
"""Writes docs/results/offline/references/README.md from the per-run JSON files.

One table per env: method, seeds, updates, real return mean ± std over all seeds ×
episodes, normalised score, episode length, CPU seconds of training and evaluation;
then the commands that produced each row (from the JSON files) and their dates.

    python3 lab/offline/summary.py            # standard library only
"""

from __future__ import annotations

import collections
import glob
import json
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(HERE, ".."))
import d4rl_like as dl  # noqa: E402  (the env table, D4RL's normalised score; standard library)
from d4rl_like import normalised as norm  # noqa: E402

RES = os.path.join(ROOT, "docs", "results", "offline", "references")
ORDER = ["behaviour-random", "behaviour-medium", "behaviour-expert", "bc", "td3bc", "iql", "sac-online", "rlsysid-offline"]
NAMES = {"behaviour-random": "behaviour: random", "behaviour-medium": "behaviour: medium",
         "behaviour-expert": "behaviour: expert", "bc": "BC (d3rlpy)",
         "td3bc": "TD3+BC (d3rlpy)", "iql": "IQL (d3rlpy)",
         "sac-online": "SAC in the real env (SB3, upper reference)",
         "rlsysid-offline": "**rlsysid offline** (in the model)",
         "rlsysid-offline-penalised": "rlsysid offline, kept by the penalised rule (before members-mean)",
         "rlsysid-offline-sim": "rlsysid offline in the ensemble trained on the falls (data/experiments/; Hopper's is the shipped policy)"}



def members(d):
    """The members' estimate and its gap, two table cells."""
    m = d.get("model_estimate_members")
    return "— | —" if not m else f"{m['return_mean']:.1f} | {100 * m['hacker_gap']:+.0f} %"

def pstd(x):
    return statistics.pstdev(x) if len(x) > 1 else 0.0


def main():
    lines = []
    w = lines.append
    w("# Model-free offline-RL references in real MuJoCo")
    w("")
    w("The numbers a policy trained offline inside rlsysid's learned models has to beat: "
      "d3rlpy 2.8.1's TD3+BC, IQL and BC trained on `data/<env>-mixed-train-v2.hdf5` (the "
      "D4RL-like mixed files: random, medium, expert, medium-replay in equal parts), and the "
      "data's own behaviour policies, all evaluated in the real Gymnasium v5 env (default "
      "kwargs: terminate_when_unhealthy, 1000-step limit), 10 episodes per run, deterministic "
      "actions, reset seeds 10000 … 10009 (used for nothing else). Made by "
      "`lab/offline/references.py` (see [lab/offline/README.md]"
      "(../../../../lab/offline/README.md)); this page by `lab/offline/summary.py`.")
    w("")
    w("* **return**: mean ± std over all episodes of all seeds (seeds × 10 episodes); "
      "**normalised**: 100 (R − R_random) / (R_expert − R_random) of the mean return with "
      "D4RL's reference returns, as data/README.md defines it (Hopper −20.3 / 3234.3, "
      "Walker2d 1.6 / 4592.3, HalfCheetah −280.2 / 12135.0); **seed spread**: std over seeds "
      "of the per-seed normalised mean (— for one seed).")
    w("* **updates**: gradient updates per run. d3rlpy's reproductions train 500 000; "
      "these runs train 20 000, the CPU budget (one thread, `nice -n 19`, 2 cores shared "
      "with compilers that left it 2–45 % of a core; the choice and the measured update "
      "rates: [lab/offline/README.md](../../../../lab/offline/README.md#times-and-the-budget)), "
      "so they are references at this budget, not converged scores.")
    w("* **Hyperparameters** are d3rlpy's published reproduction settings for D4RL mujoco "
      "(`reproductions/offline/td3_plus_bc.py`, `iql.py`; IQL's cosine learning-rate "
      "schedule spans the run's updates, as in the reproduction, where T_max equals its "
      "n_steps) and `BCConfig()`'s defaults, chosen before and without looking at these "
      "evaluation returns; nothing was tuned.")
    w("* **CPU s**: process CPU seconds of training (summed over resumed segments) / of the "
      "10 evaluation episodes, per run (mean over seeds).")
    w("* **rlsysid offline**: `rlsysid offline`'s policy, learned only inside the system's shipped "
      "5-member ensemble from the same training file (TD3+BC on recorded and MOPO-penalised model "
      "transitions, [docs/method.md §7](../../../method.md#7-control-policies-learned-offline-inside-a-model)), "
      "the actor the model scored best, at the references' 20 000 updates; its one per-system setting "
      "(α) was chosen on other reset seeds ([../development/](../development/README.md)). "
      "Made by `lab/offline/run_rlsysid.sh`; seed 0's are `data/policies/<env>-offline.safetensors`. "
      "**SAC in the real env**: SB3's SAC trained in MuJoCo itself for the same 20 000 updates "
      "(`lab/offline/online_sac.py`), the upper reference.")
    w("* The behaviour policies are played deterministically (mean action) here; "
      "data/README.md's policy table uses sampled actions (as the data was recorded), so "
      "its numbers differ.")
    w("")
    cmds = []
    for env, env_id in ((e.key, e.gym_id) for e in dl.ENVS.values()):
        files = sorted(glob.glob(os.path.join(RES, env, "*.json")))
        if not files:
            continue
        by = collections.defaultdict(list)
        for f in files:
            with open(f) as fh:
                d = json.load(fh)
            by[d["method"]].append(d)
            cmds.append((d.get("date_utc", "?"), d["command"], os.path.relpath(f, RES)))
        w(f"## {env_id} (`data/{env}-mixed-train-v2.hdf5`)")
        w("")
        w("| method | seeds | updates | return (mean ± std) | normalised | seed spread | "
          "episode length (mean, min–max) | train CPU s | eval CPU s |")
        w("|---|---|---|---|---|---|---|---|---|")
        for m in sorted(by, key=lambda k: ORDER.index(k) if k in ORDER else 99):
            runs = sorted(by[m], key=lambda d: d["seed"] if d["seed"] is not None else -1)
            rets = [r for d in runs for r in d["eval"]["returns"]]
            lens = [n for d in runs for n in d["eval"]["lengths"]]
            mean = statistics.fmean(rets)
            seeds = ", ".join(str(d["seed"]) for d in runs) if runs[0]["seed"] is not None else "—"
            per_seed = [norm(env, statistics.fmean(d["eval"]["returns"])) for d in runs]
            spread = f"{pstd(per_seed):.1f}" if len(runs) > 1 else "—"
            ups = sorted({d["updates"] for d in runs if d.get("updates")})
            ups_s = ", ".join(f"{u:,}" for u in ups) if ups else "—"
            tcpu = [d["train_cpu_s"] for d in runs if d.get("train_cpu_s") is not None]
            tcpu_s = f"{statistics.fmean(tcpu):,.0f}" if tcpu else "—"
            ecpu = statistics.fmean(d["eval"]["eval_cpu_s"] for d in runs)
            w(f"| {NAMES.get(m, m)} | {seeds} | {ups_s} | {mean:.1f} ± {pstd(rets):.1f} | "
              f"{norm(env, mean):.1f} | {spread} | {statistics.fmean(lens):.0f} "
              f"({min(lens)}–{max(lens)}) | {tcpu_s} | {ecpu:.1f} |")
        w("")
        ours = [d for m in by for d in by[m] if d.get("model_estimate")]
        if ours:
            w("The offline policies beside the model's own estimate of them, from the same start "
              "states (the real episodes' first states, `rlsysid simulate` in the run's model): the "
              "**hacker gap** (model − real) / real of the mean return, for the ensemble mean's return and "
              "for the mean of the members' own returns (each member driving the policy alone: the "
              "estimate quoted, chosen on the development records; — where a record predates it); "
              "**ρ(u, error)**: Spearman rank "
              "correlation, over the real episodes' steps, of the ensemble's disagreement u (the "
              "learner's penalty) with the real one-step error of the ensemble's mean prediction.")
            w("")
            w("| method | seed | real return | ensemble mean's estimate | gap | members' estimate | gap | "
              "ρ(u, error) | kept at update | train CPU s |")
            w("|---|---|---|---|---|---|---|---|---|---|")
            for d in sorted(ours, key=lambda d: (d["method"], d["seed"])):
                e, est, u = d["eval"], d["model_estimate"], d["uncertainty"]
                w(f"| {NAMES.get(d['method'], d['method'])} | {d['seed']} | {e['return_mean']:.1f} ± "
                  f"{e['return_std']:.1f} | {est['return_mean']:.1f} | {100 * est['hacker_gap']:+.0f} % | "
                  f"{members(d)} | "
                  f"{u['spearman_u_vs_error']:.2f} | {d['policy']['selected_at_update']:,} | "
                  f"{d['train_cpu_s']:.0f} |")
            w("")
    w("## The commands, as each JSON file records them")
    w("")
    w("Run from the repository root with `.venv-torch` (torch CPU, d3rlpy 2.8.1: "
      "`bash lab/pytorch/setup.sh`); the driver `lab/offline/run.sh` runs them in "
      "this order, niced, one at a time, skipping finished results and resuming "
      "interrupted runs from their checkpoints: `nohup bash lab/offline/run.sh "
      "> runs/offline/driver.log 2>&1 &` (each command below under `nice -n 19`, "
      "`OMP_NUM_THREADS=1`).")
    w("")
    w("| date (UTC) | result | command |")
    w("|---|---|---|")
    for date, cmd, f in sorted(cmds, key=lambda c: c[0]):
        w(f"| {date} | `{f}` | `{cmd}` |")
    w("")
    out = os.path.join(RES, "README.md")
    os.makedirs(RES, exist_ok=True)
    with open(out + ".tmp", "w") as fh:
        fh.write("\n".join(lines))
    os.replace(out + ".tmp", out)
    print(f"wrote {os.path.relpath(out, ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
