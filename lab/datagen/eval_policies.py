#!/usr/bin/env python3
"""Mean return of policy files (numpy runner; the generator's venv, no PyTorch).

Runs each policy file for ``--episodes`` whole episodes in the generator's env
(terminate_when_unhealthy on, 1000-step limit) and prints one JSON line per file:
mean / std / min / max return, D4RL's normalised score 100 (R - R_random) / (R_expert -
R_random) with D4RL's reference returns, mean episode length and mean rootx gain.
Actions are sampled (``--deterministic`` for the mean action): the datasets are
recorded with sampled actions, so that is the return the levels are chosen by.

    .venv-datagen/bin/python lab/datagen/eval_policies.py --env hopper \\
        --episodes 10 runs/policies/hopper-ppo-s1/snap-0*.safetensors
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, "..")]
import d4rl_like as dl  # noqa: E402  (the env table, D4RL's normalised score)
from policy_np import load_policy  # noqa: E402


def run_episodes(env_key, policy, episodes, seed, deterministic=False, uniform=False):
    """Returns, lengths and rootx gains of whole episodes (seeded resets and noise)."""
    import gymnasium as gym

    e = dl.ENVS[env_key]
    env = gym.make(e.gym_id, max_episode_steps=dl.MAX_EPISODE_STEPS, **e.kwargs)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    rets, lens, dx = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed * 1000 + ep)
        x0 = float(env.unwrapped.data.qpos[0])
        ret, n, done = 0.0, 0, False
        while not done:
            if uniform:
                a = rng.uniform(-1.0, 1.0, env.action_space.shape)
            else:
                a, _ = policy.act(obs, rng, deterministic)
            obs, r, term, trunc, _ = env.step(np.asarray(a, dtype=np.float32))
            ret += float(r)
            n += 1
            done = term or trunc
        rets.append(ret)
        lens.append(n)
        dx.append(float(env.unwrapped.data.qpos[0]) - x0)
    env.close()
    return np.array(rets), np.array(lens), np.array(dx)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", choices=sorted(dl.ENVS), required=True)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--deterministic", action="store_true")
    ap.add_argument("--uniform", action="store_true", help="also evaluate uniform random actions")
    ap.add_argument("policies", nargs="*")
    args = ap.parse_args(argv)
    items = [("uniform", None)] if args.uniform else []
    items += [(p, load_policy(p)) for p in args.policies]
    for name, pol in items:
        rets, lens, dx = run_episodes(args.env, pol, args.episodes, args.seed,
                                      args.deterministic, uniform=pol is None)
        print(json.dumps({"policy": name, "episodes": args.episodes,
                          "return_mean": round(float(rets.mean()), 1),
                          "return_std": round(float(rets.std()), 1),
                          "return_min": round(float(rets.min()), 1),
                          "return_max": round(float(rets.max()), 1),
                          "normalised": round(dl.normalised(args.env, rets.mean()), 1),
                          "len_mean": float(lens.mean()),
                          "rootx_gain_mean": round(float(dx.mean()), 2)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
