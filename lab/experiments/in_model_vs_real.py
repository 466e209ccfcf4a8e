#!/usr/bin/env python3
"""A policy trained inside the learned Hopper model, evaluated in the real Hopper-v5, next
to the same algorithm trained for the same number of steps in the real env.

  python lab/experiments/in_model_vs_real.py --steps 200000 --out runs/in-model   # ≈ 10-20 min on 2 cores

Needs torch, stable-baselines3, gymnasium[mujoco], h5py and the rlsysid wheel (the
PyTorch venv of lab/pytorch/setup.sh plus `pip install target/wheels/rlsysid-*.whl`).

What it does, with one torch thread:
1. steps/s of the real env and of the learned env, one env and batched over 256 states
   (random actions; the learned env through `LearnedEnv`, `LearnedVecEnv` and the raw
   `ModelStepper`; the real one through `gym.make` and a `SyncVectorEnv` of 256);
2. PPO (SB3's defaults with VecNormalize, as the dataset's behaviour policies were
   trained: lab/datagen/train_policies.py) for --steps steps in `LearnedEnv` over
   data/models/hopper-mixed-rollout.safetensors (start states: the first rows of the
   episodes of data/hopper-mixed-train-v2.hdf5), then evaluated for --episodes episodes
   in the real Hopper-v5;
3. the same PPO for the same steps in the real Hopper-v5, evaluated the same way;
4. the dataset's behaviour policies (random, medium, expert; data/policies, run in numpy)
   in both envs from the same start states: how well the model predicts their returns;
5. where the model misleads the in-model policy: for the real evaluation episodes, the
   return the model predicts for the same policy from the same start state (closed loop
   in `LearnedEnv`), and along the real trajectories the model's one-step errors of the
   reward, of rootz / rooty (the health test's variables) and of its termination.
Returns are also given D4RL-normalised as data/README.md does (random −20.272305,
expert 3234.3), with the dataset's behaviour policies as reference points.
Writes OUT/result.json and prints a summary.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "data/models/hopper-mixed-rollout.safetensors"
DATA = ROOT / "data/hopper-mixed-train-v2.hdf5"
sys.path[:0] = [str(ROOT / "lab"), str(ROOT / "lab/datagen")]
import d4rl_like as dl  # noqa: E402  (D4RL's normalised score)


def normalised(r: float) -> float:
    return dl.normalised("hopper", r)


def bench(seconds: float = 3.0) -> dict:
    import gymnasium as gym

    import rlsysid
    from rlsysid.gym import LearnedEnv, LearnedVecEnv

    rng = np.random.default_rng(0)
    out = {}

    def time_single(env, label):
        env.reset(seed=0)
        acts = rng.uniform(-1, 1, (4096, 3)).astype(np.float32)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for k in range(256):
                _, _, term, trunc, _ = env.step(acts[(n + k) % 4096])
                if term or trunc:
                    env.reset()
            n += 256
        out[label] = n / (time.perf_counter() - t0)

    def time_batch(step, n_envs, label):
        acts = rng.uniform(-1, 1, (16, n_envs, 3)).astype(np.float32)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            step(acts[n % 16])
            n += 1
        out[label] = n * n_envs / (time.perf_counter() - t0)

    time_single(gym.make("Hopper-v5"), "real_single")
    time_single(LearnedEnv(MODEL, DATA), "learned_single")
    venv = LearnedVecEnv(MODEL, DATA, 256)
    venv.reset(seed=0)
    time_batch(venv.step, 256, "learned_vec256")
    stepper = rlsysid.ModelStepper(rlsysid.load(MODEL), 256)
    q, v = venv._stepper.state()
    stepper.set_state(q, v)

    def raw(a):
        stepper.step(a)
        stepper.set_state(q, v)  # stay inside the data's states

    time_batch(raw, 256, "learned_stepper256")
    real_vec = gym.vector.SyncVectorEnv([lambda: gym.make("Hopper-v5") for _ in range(256)])
    real_vec.reset(seed=0)
    time_batch(real_vec.step, 256, "real_syncvec256")
    real_vec.close()
    return out


def make_ppo(env, seed):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: env]), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}})
    return model, venv


def policy_fn(model, venv):
    def act(obs):
        o = venv.normalize_obs(np.asarray(obs, dtype=np.float64)[None])
        a, _ = model.predict(o, deterministic=True)
        return np.clip(a[0], -1, 1).astype(np.float32)
    return act


def run_episode(env, act, seed=None, start=None, max_steps=1000):
    """Returns (return, length, states (qpos, qvel) before each step, actions, rewards, terms)."""
    if start is None:
        obs, _ = env.reset(seed=seed)
    else:
        env.reset(seed=0)
        obs = env.set_state(*start)
    ret, qs, vs, acts, rews, terms = 0.0, [], [], [], [], []
    for t in range(max_steps):
        if hasattr(env, "unwrapped") and hasattr(env.unwrapped, "data"):
            d = env.unwrapped.data
            qs.append(d.qpos.copy()); vs.append(d.qvel.copy())
        else:
            q, v = env.state(); qs.append(q.copy()); vs.append(v.copy())
        a = act(obs)
        obs, r, term, trunc, _ = env.step(a)
        acts.append(a); rews.append(r); terms.append(term)
        ret += r
        if term or trunc:
            break
    if hasattr(env, "unwrapped") and hasattr(env.unwrapped, "data"):
        d = env.unwrapped.data
        qs.append(d.qpos.copy()); vs.append(d.qvel.copy())
    else:
        q, v = env.state(); qs.append(q.copy()); vs.append(v.copy())
    return ret, len(acts), np.array(qs), np.array(vs), np.array(acts), np.array(rews), np.array(terms)


def evaluate(label, act, episodes, seed0):
    """Real returns, and the model's view of the same policy from the same starts."""
    import gymnasium as gym

    import rlsysid
    from rlsysid.gym import LearnedEnv

    real = gym.make("Hopper-v5")
    model = rlsysid.load(MODEL)
    task = rlsysid.Task("Hopper")
    learned = LearnedEnv(model, DATA)
    rows = []
    for k in range(episodes):
        ret, n, qs, vs, acts, rews, terms = run_episode(real, act, seed=seed0 + k)
        start = (qs[0].astype(np.float32), vs[0].astype(np.float32))
        pret, pn, *_ = run_episode(learned, act, start=start)
        # one-step: the model from each real state under the real action
        q0, v0 = qs[:-1].astype(np.float32), vs[:-1].astype(np.float32)
        mq, mv = model.step(q0, v0, acts)
        mr, mt, _ = task.score(q0, mq, mv, acts)
        rq, rt, _ = task.score(q0, qs[1:].astype(np.float32), vs[1:].astype(np.float32), acts)
        rows.append({
            "real_return": ret, "real_len": n,
            "model_return_same_start": pret, "model_len_same_start": pn,
            "one_step_reward_mae": float(np.abs(mr - rews).mean()),
            "one_step_reward_bias": float((mr - rews).mean()),
            "one_step_rootz_mae": float(np.abs(mq[:, 1] - qs[1:, 1]).mean()),
            "one_step_rooty_mae": float(np.abs(mq[:, 2] - qs[1:, 2]).mean()),
            "one_step_xvel_mae": float(np.abs((mq[:, 0] - q0[:, 0]) - (qs[1:, 0] - q0[:, 0])).mean() / task.dt),
            "term_real": bool(terms[-1]),
            "term_model_one_step_at_real_end": bool(mt[-1]),
            "term_model_one_step_false_alarms": int(mt[:-1].sum()),
            "core_reward_vs_real_max": float(np.abs(rq - rews).max()),
        })
        print(f"  {label} ep {k}: real {ret:8.1f} ({n} steps)  model-predicted {pret:8.1f} ({pn} steps)  "
              f"1-step reward MAE {rows[-1]['one_step_reward_mae']:.3f}", flush=True)
    rets = np.array([r["real_return"] for r in rows])
    preds = np.array([r["model_return_same_start"] for r in rows])
    return {
        "episodes": rows,
        "real_return_mean": float(rets.mean()), "real_return_std": float(rets.std()),
        "real_normalised": normalised(float(rets.mean())),
        "model_predicted_return_mean": float(preds.mean()),
        "real_len_mean": float(np.mean([r["real_len"] for r in rows])),
    }


def behaviour(episodes):
    """The dataset's behaviour policies (data/policies, numpy) in the real env and, from the
    same start states, in the learned env: how well the model predicts their returns."""
    from policy_np import load_policy

    out = {}
    for level in ("random", "medium", "expert"):
        pol = load_policy(str(ROOT / f"data/policies/hopper-{level}.safetensors"))
        rng = np.random.default_rng(7)

        def act(obs, pol=pol, rng=rng):
            a, _ = pol.act(obs, rng=rng, deterministic=False)
            return np.asarray(a, dtype=np.float32)

        ev = evaluate(f"behaviour-{level}", act, episodes, seed0=2000)
        out[level] = {k: v for k, v in ev.items() if k != "episodes"} | {
            "model_len_mean": float(np.mean([r["model_len_same_start"] for r in ev["episodes"]])),
            "one_step_reward_mae": float(np.mean([r["one_step_reward_mae"] for r in ev["episodes"]])),
            "one_step_rootz_mae": float(np.mean([r["one_step_rootz_mae"] for r in ev["episodes"]])),
            "one_step_rooty_mae": float(np.mean([r["one_step_rooty_mae"] for r in ev["episodes"]])),
            # of the real falls, how many the model's one-step prediction from the state
            # before the fall also calls a fall; and its falls where the real state is healthy
            "real_falls": int(sum(r["term_real"] for r in ev["episodes"])),
            "model_one_step_agrees_on_falls": int(sum(r["term_real"] and r["term_model_one_step_at_real_end"] for r in ev["episodes"])),
            "model_one_step_false_falls": int(sum(r["term_model_one_step_false_alarms"] for r in ev["episodes"])),
        }
    return out


def train(env_kind, steps, seed):
    import gymnasium as gym

    from rlsysid.gym import LearnedEnv

    env = LearnedEnv(MODEL, DATA) if env_kind == "learned" else gym.make("Hopper-v5")
    model, venv = make_ppo(env, seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    venv.training = False
    return model, venv, wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/in-model-vs-real")
    ap.add_argument("--only", choices=["bench", "behaviour", "learned", "real", "all"], default="all")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "result.json"
    # parts run separately (--only) share one result file
    result = json.loads(path.read_text()) if path.exists() else {}
    result.update({"steps": args.steps, "seed": args.seed, "algo": "PPO (SB3 defaults, VecNormalize)",
                   "model": str(MODEL.relative_to(ROOT)), "starts": str(DATA.relative_to(ROOT))})
    if args.only in ("bench", "all"):
        result["steps_per_s"] = bench()
        print("steps/s:", json.dumps(result["steps_per_s"], indent=1), flush=True)
    if args.only in ("behaviour", "all"):
        result["behaviour_policies"] = behaviour(args.episodes)
        path.write_text(json.dumps(result, indent=1))
    for kind in ("learned", "real"):
        if args.only not in (kind, "all"):
            continue
        print(f"training PPO for {args.steps} steps in the {kind} env", flush=True)
        model, venv, wall = train(kind, args.steps, args.seed)
        model.save(args.out / f"ppo-{kind}.zip")
        venv.save(str(args.out / f"ppo-{kind}-vecnormalize.pkl"))
        ev = evaluate(kind, policy_fn(model, venv), args.episodes, seed0=1000)
        ev["train_wall_s"] = wall
        result[f"trained_in_{kind}"] = ev
        path.write_text(json.dumps(result, indent=1))
    if "trained_in_learned" in result and "trained_in_real" in result:
        a, b = result["trained_in_learned"]["real_return_mean"], result["trained_in_real"]["real_return_mean"]
        result["ratio_in_model_over_real"] = a / b if b else None
        print(f"in-model policy in real Hopper-v5: {a:.1f} ({normalised(a):.1f}); real-trained: {b:.1f} "
              f"({normalised(b):.1f}); ratio {a / b:.2f}")
    path.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
