#!/usr/bin/env python3
"""The upper reference: stable-baselines3 SAC trained in the *real* Gymnasium v5 env for as
many updates as the offline learners get (20 000: one update per env step after SB3's 100
random steps), evaluated like them on the reset seeds 10000 … 10009.

It sees the simulator the offline learners never do, so it bounds what a policy learns in
the same number of updates with unlimited fresh data; at this budget SAC is far from
converged (SB3's zoo trains 1 000 000 steps).

    .venv-torch/bin/python lab/offline/online_sac.py --env hopper --seed 0

writes docs/results/offline/references/<env>/sac-online-s<seed>.json (the references'
format, tabled by summary.py). SB3's defaults (256 × 256, lr 3·10⁻⁴, batch 256, τ 0.005,
auto-α), chosen before any evaluation.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [HERE, os.path.join(ROOT, "lab")]
import d4rl_like as dl  # noqa: E402
from references import atomic_json, base_record, evaluate, rel, versions  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", choices=sorted(dl.ENVS), required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--eval-seed-base", type=int, default=10_000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out-root", default=os.path.join(ROOT, "docs", "results", "offline", "references"))
    args = ap.parse_args()
    out = os.path.join(args.out_root, args.env, f"sac-online-s{args.seed}.json")
    if os.path.exists(out):
        print(f"{rel(out)} exists, skipped")
        return
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(args.threads)
    env = gym.make(dl.ENVS[args.env].gym_id)
    model = SAC("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0)
    cpu0, wall0 = time.process_time(), time.time()
    model.learn(total_timesteps=args.steps + model.learning_starts)
    train_cpu = time.process_time() - cpu0
    rec = base_record(args, "sac-online")
    rec.update({"seed": args.seed, "updates": args.steps, "env_steps": args.steps + model.learning_starts,
                "train_cpu_s": round(train_cpu, 1), "train_wall_s": round(time.time() - wall0, 1),
                "config": "stable-baselines3 SAC('MlpPolicy') defaults, in the real env"})
    rec["eval"] = evaluate(args.env, lambda o: model.predict(o, deterministic=True)[0], args.episodes,
                           args.eval_seed_base)
    rec["versions"] = versions()
    atomic_json(out, rec)
    e = rec["eval"]
    print(f"{args.env} sac-online s{args.seed}: {e['return_mean']:.1f} ± {e['return_std']:.1f} "
          f"(normalised {e['normalised_mean']:.1f}), {train_cpu:.0f} CPU s -> {rel(out)}")


if __name__ == "__main__":
    main()
