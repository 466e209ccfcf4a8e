#!/usr/bin/env python3
"""Writes docs/results/offline/development/README.md: the runs every choice of the offline
learner's settings was made on, in real MuJoCo on the development reset seeds
20000 … 20009 (never the evaluation seeds 10000 … 10009 of the references' table).

Each JSON there is lab/offline/evaluate.py's record of one development run
(`--seed-base 20000 --method dev-<tag>-<file>`), the run trained by

    rlsysid offline --model data/models/<env>-mixed-ensemble.safetensors \\
        --data data/<env>-mixed-train-v2.hdf5 --out runs/offline/rlsysid/dev-<env>-<tag> [flags]

    python3 lab/offline/dev_summary.py        # standard library only
"""

from __future__ import annotations

import glob
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
DEV = os.path.join(ROOT, "docs", "results", "offline", "development")


def main():
    rows = []
    for f in sorted(glob.glob(os.path.join(DEV, "*", "*.json"))):
        d = json.load(open(f))
        s = d["settings"]
        model = d["inputs"]["model"]["path"].rsplit("/", 1)[-1].replace(".safetensors", "")
        rows.append((d["env"], s["alpha"], s["horizon"], d["policy"]["file"].rsplit("/", 1)[-1], d, model))
    lines = [
        "# Development runs of the offline learner (reset seeds 20000 … 20009)",
        "",
        "The settings the shipped offline policies were trained with were chosen here, on real "
        "episodes of the development reset seeds 20000 … 20009, and judged in "
        "[../references/](../references/README.md) on the evaluation seeds 10000 … 10009, which no "
        "choice saw. One training seed (0), 20 000 updates, the system's shipped 5-member ensemble, "
        "every other setting at `rlsysid offline`'s defaults. `policy.safetensors` is the actor the "
        "model scored best (penalised), `policy-last.safetensors` the last; the rule (keep the "
        "model's best) was fixed before any of these runs.",
        "",
        "| system | model | α | model rollouts h | training seed | policy | real return | model's estimate | hacker gap | ρ(u, error) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env, alpha, h, pol, d, model in sorted(rows, key=lambda r: (r[0], r[5], -r[1], -r[2], r[4]["seed"], r[3])):
        e, est, u = d["eval"], d["model_estimate"], d["uncertainty"]
        rho = u["spearman_u_vs_error"]
        lines.append(f"| {env} | `{model}` | {alpha:g} | {h} | {d['seed']} | `{pol}` | {e['return_mean']:.1f} ± "
                     f"{e['return_std']:.1f} | {est['return_mean']:.1f} | {100 * est['hacker_gap']:+.0f} % | "
                     f"{'—' if rho is None else f'{rho:.2f}'} |")
    lines += [
        "",
        "α (TD3+BC's weight of the Q term against cloning the best quarter of the episodes) is chosen "
        "per system as the best `policy.safetensors` of {0, 1, 2.5}; h = 0 (no model rollouts: TD3+BC "
        "with the same cloning target on the recorded transitions alone) measures what the model's "
        "rollouts add; `walker2d-mixed-rollout` (one model, no disagreement to penalise or to keep "
        "the policy by) against its ensemble measures what the ensemble adds. The paper's SAC-trained "
        "model reads a window of 10 past rows and so cannot be stepped from a state: it is no "
        "simulator for this learner. Training seeds 1 and 2 of Walker2d are the evaluation's runs "
        "(`runs/offline/rlsysid/walker2d-s{1,2}`), played here after their evaluation showed them "
        "falling: they fall on these seeds too, so it is the training seed, not the reset seeds.",
        "",
    ]
    with open(os.path.join(DEV, "README.md"), "w") as f:
        f.write("\n".join(lines))


if __name__ == "__main__":
    main()
