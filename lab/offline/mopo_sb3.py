#!/usr/bin/env python3
"""A first offline policy trained only inside rlsysid's shipped ensemble (MOPO-style, SB3 SAC).

The policy never touches the real system while it learns: stable-baselines3's SAC runs
in an environment whose step is the shipped 5-member ensemble of
``data/models/<env>-mixed-ensemble.safetensors``, as MOPO (Yu et al. 2020) uses a learned
ensemble:

- **branched rollouts**: every model episode starts from a state of the training file
  (``data/<env>-mixed-train-v2.hdf5``; the states the models were trained on) and is
  truncated after ``--rollout-len`` steps (5), where the models are still accurate;
- **a random member per step**: all members predict from the current state, one of them
  (uniformly) gives the next state, reward and termination (the Gymnasium v5 reward and
  health rule on the predicted transition, ``rlsysid.ModelStepper``; no hedge);
- **uncertainty penalty**: r − λ·u, u = max over members of the distance of a member's
  predicted observation from the members' mean (the ensemble's disagreement, in the
  observation's units), λ = ``--penalty`` (1);
- **real transitions mixed in**: for every 19 model transitions one transition of the
  training file goes into the replay buffer (MOPO's real ratio 0.05).

Defaults are MOPO's and SB3's published ones (SAC 2 × 256, lr 3e-4, batch 256, γ 0.99),
fixed before any evaluation return was seen. The policy is evaluated in the real
Gymnasium v5 env (deterministic, 10 episodes, reset seeds 10 000 … 10 009, the seeds of
``references.py``, which nothing here trains or selects on), with the model-predicted
return of the same policy from the same start states (the rollout model stepped for up to
1000 steps, its termination applied: the "hacker gap"). The policy is saved in the layout
of ``data/policies/`` (SB3 SAC actor, ``algo`` = sac) and played back through the numpy
runner ``lab/datagen/policy_np.py``, checked against SB3's own actions.

    .venv-torch/bin/python lab/offline/mopo_sb3.py --env hopper --seed 0 --updates 20000

Needs ``.venv-torch`` with the rlsysid wheel installed into it (``bash
scripts/python-test.sh`` installs it there where the venv exists). One thread. Writes
``docs/results/offline/mopo/<env>-s<seed>.json`` and the policy under
``runs/offline/mopo/``. No checkpoint: a run of 20 000 updates takes minutes.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import json
import sys
import time

import gymnasium as gym
import h5py
import numpy as np

import rlsysid

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [os.path.join(ROOT, "lab"), os.path.join(ROOT, "lab", "datagen")]
import d4rl_like as dl  # noqa: E402  (the env table, D4RL's normalised score)
from d4rl_like import normalised  # noqa: E402

EVAL_SEED_BASE = 10_000
REAL_EVERY = 19  # one real transition per 19 model ones: MOPO's real ratio 0.05


def training_data(env_key):
    """The training file's rows: states, observations, actions, rewards, next obs, dones."""
    with h5py.File(os.path.join(ROOT, "data", f"{env_key}-mixed-train-v2.hdf5"), "r") as f:
        return {k: f[p][:] for k, p in [("qpos", "infos/qpos"), ("qvel", "infos/qvel"),
                                          ("obs", "observations"), ("act", "actions"),
                                          ("rew", "rewards"), ("next", "next_observations"),
                                          ("term", "terminals")]}


class EnsembleEnv(gym.Env):
    """The ensemble as a Gymnasium env: branched, penalised, a random member per step."""

    def __init__(self, ensemble, data, rollout_len, penalty, seed):
        self.members = [rlsysid.ModelStepper(m, 1) for m in ensemble.members]
        self.data, self.rollout_len, self.penalty = data, rollout_len, penalty
        obs_dim = data["obs"].shape[1]
        na = data["act"].shape[1]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (na,), np.float32)
        self.rng = np.random.default_rng(seed)
        self.t = 0
        self.penalties = []

    def _set(self, q, v):
        for m in self.members:
            m.set_state(q[None].astype(np.float32), v[None].astype(np.float32))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        i = int(self.rng.integers(len(self.data["obs"])))
        self._set(self.data["qpos"][i], self.data["qvel"][i])
        self.t = 0
        return self.data["obs"][i].astype(np.float32), {}

    def step(self, action):
        a = np.asarray(action, dtype=np.float32)[None]
        outs = [m.step(a) for m in self.members]
        obs = np.stack([o[0][0] for o in outs])
        k = int(self.rng.integers(len(self.members)))
        u = float(np.max(np.linalg.norm(obs - obs.mean(axis=0), axis=1)))
        self.penalties.append(u)
        q, v = self.members[k].state()
        self._set(q[0], v[0])
        self.t += 1
        reward = float(outs[k][1][0]) - self.penalty * u
        terminated = bool(outs[k][2][0])
        truncated = self.t >= self.rollout_len
        return obs[k].astype(np.float32), reward, terminated, truncated, {"u": u}


def mix_real(data, seed):
    """An SB3 callback adding one training-file transition per REAL_EVERY model steps."""
    from stable_baselines3.common.callbacks import BaseCallback

    rng = np.random.default_rng(seed + 1)

    class MixReal(BaseCallback):
        def _on_step(self):
            if self.num_timesteps % REAL_EVERY == 0:
                i = int(rng.integers(len(data["obs"])))
                self.model.replay_buffer.add(data["obs"][i][None], data["next"][i][None], data["act"][i][None],
                                             np.array([data["rew"][i]]), np.array([bool(data["term"][i])]),
                                             [{}])
            return True

    return MixReal()


def model_return(model, task_env, policy, q0, v0, steps=1000):
    """The return the rollout model predicts for `policy` from (q0, v0), its termination on."""
    s = rlsysid.ModelStepper(model, 1)
    s.set_state(q0[None].astype(np.float32), v0[None].astype(np.float32))
    obs = np.concatenate([q0[1:], np.clip(v0, -10, 10)])
    total, n = 0.0, 0
    for _ in range(steps):
        a, _ = policy.act(obs, deterministic=True)
        o, r, done = s.step(np.asarray(a, dtype=np.float32)[None])
        total += float(r[0])
        n += 1
        obs = o[0]
        if bool(done[0]) and task_env:
            break
    return total, n


def summary(res_dir):
    """docs/results/offline/mopo/README.md from every result there, beside the references."""
    rows = []
    for name in sorted(os.listdir(res_dir)):
        if name.endswith(".json"):
            with open(os.path.join(res_dir, name)) as f:
                rows.append(json.load(f))
    refs = os.path.join(ROOT, "docs", "results", "offline", "references")
    lines = ["# MOPO-style SB3 SAC inside the shipped ensemble, in real MuJoCo (generated by lab/offline/mopo_sb3.py)",
             "", "A policy trained only inside `data/models/<env>-mixed-ensemble.safetensors` (branched rollouts "
             "from training states, a random member per step, reward − λ·disagreement, 5 % real transitions; "
             "the script's docstring has every setting), evaluated in the real Gymnasium v5 env on reset seeds "
             "10 000 … 10 009 (deterministic). **Model return**: what the shipped `rollout` model predicts for "
             "the same policy from the same start states (its termination applied); **gap**: (model − real) / real. "
             f"The model-free references and the behaviour policies on the same seeds: [references]({os.path.relpath(refs, res_dir)}/README.md).",
             "", "| system | seed | updates | real return | normalised | length | model return | gap | train CPU s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['env']} | {r['seed']} | {r['updates']:,} | {r['return_mean']:.1f} ± {r['return_std']:.1f} | "
                     f"{r['normalised']:.1f} | {r['length_mean']:.0f} | {r['model_return_mean']:.1f} | "
                     f"{100 * r['hacker_gap']:+.0f} % | {r['train_cpu_s']:.0f} |")
    lines += ["", "Commands: " + "; ".join(f"`.venv-torch/bin/python {r['command']}`" for r in rows)]
    with open(os.path.join(res_dir, "README.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--summary", action="store_true", help="only write the results page from the JSON files")
    ap.add_argument("--env", choices=sorted(dl.ENVS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--updates", type=int, default=20_000)
    ap.add_argument("--rollout-len", type=int, default=5)
    ap.add_argument("--penalty", type=float, default=1.0)
    ap.add_argument("--episodes", type=int, default=10)
    args = ap.parse_args()
    res_dir = os.path.join(ROOT, "docs", "results", "offline", "mopo")
    if args.summary:
        return summary(res_dir)
    if args.env is None:
        ap.error("--env is required (or --summary)")
    import torch
    from stable_baselines3 import SAC
    from train_policies import actor_tensors
    from safetensors.numpy import save_file
    from policy_np import load_policy

    torch.set_num_threads(1)
    data = training_data(args.env)
    ens = rlsysid.load(os.path.join(ROOT, "data", "models", f"{args.env}-mixed-ensemble.safetensors"))
    rollout = rlsysid.load(os.path.join(ROOT, "data", "models", f"{args.env}-mixed-rollout.safetensors"))
    env = EnsembleEnv(ens, data, args.rollout_len, args.penalty, args.seed)
    learning_starts = 1000
    agent = SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, batch_size=256, gamma=0.99,
                tau=0.005, train_freq=1, gradient_steps=1, learning_starts=learning_starts, seed=args.seed,
                policy_kwargs={"net_arch": [256, 256]}, device="cpu", verbose=0)
    t0 = time.process_time()
    agent.learn(total_timesteps=args.updates + learning_starts, callback=mix_real(data, args.seed),
                progress_bar=False)
    train_cpu = time.process_time() - t0
    out_dir = os.path.join(ROOT, "runs", "offline", "mopo")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"{args.env}-s{args.seed}.safetensors")
    meta = {"algo": "sac", "env": dl.ENVS[args.env].gym_id, "trainer": "lab/offline/mopo_sb3.py",
            "model": f"data/models/{args.env}-mixed-ensemble.safetensors",
            "data": f"data/{args.env}-mixed-train-v2.hdf5", "updates": args.updates,
            "config": json.dumps({"rollout_len": args.rollout_len, "penalty": args.penalty, "seed": args.seed,
                                  "real_every": REAL_EVERY, "sac": "SB3 defaults, 2 x 256, lr 3e-4, batch 256"})}
    save_file(actor_tensors(agent), path + ".tmp", metadata={k: str(v) for k, v in meta.items()})
    os.replace(path + ".tmp", path)
    policy = load_policy(path)
    # the numpy runner plays SB3's actions
    probe = data["obs"][:: max(1, len(data["obs"]) // 200)]
    sb3_a, _ = agent.predict(probe, deterministic=True)
    np_a = np.stack([policy.act(o, deterministic=True)[0] for o in probe])
    runner_err = float(np.max(np.abs(sb3_a - np_a)))
    assert runner_err < 1e-4, f"numpy runner differs from SB3 by {runner_err}"
    # the real system, on seeds nothing here used
    real_env = gym.make(dl.ENVS[args.env].gym_id)
    task = rlsysid.Task(rollout.env)
    t1 = time.process_time()
    episodes = []
    for i in range(args.episodes):
        obs, _ = real_env.reset(seed=EVAL_SEED_BASE + i)
        u = real_env.unwrapped
        q0, v0 = u.data.qpos.copy(), u.data.qvel.copy()
        ret, n, done = 0.0, 0, False
        while not done:
            a, _ = policy.act(obs, deterministic=True)
            obs, r, term, trunc, _ = real_env.step(a)
            ret += float(r)
            n += 1
            done = term or trunc
        pred, pred_n = model_return(rollout, task.terminate_when_unhealthy, policy, q0, v0)
        episodes.append({"seed": EVAL_SEED_BASE + i, "return": ret, "length": n,
                         "model_return": pred, "model_length": pred_n})
    eval_cpu = time.process_time() - t1
    rets = np.array([e["return"] for e in episodes])
    preds = np.array([e["model_return"] for e in episodes])
    res = {"env": args.env, "method": "mopo-sb3", "seed": args.seed, "updates": args.updates,
           "return_mean": float(rets.mean()), "return_std": float(rets.std()),
           "normalised": normalised(args.env, float(rets.mean())),
           "length_mean": float(np.mean([e["length"] for e in episodes])),
           "model_return_mean": float(preds.mean()),
           "hacker_gap": float((preds.mean() - rets.mean()) / max(abs(rets.mean()), 1e-9)),
           "penalty_mean": float(np.mean(env.penalties)), "train_cpu_s": train_cpu, "eval_cpu_s": eval_cpu,
           "runner_max_abs_diff": runner_err, "config": json.loads(meta["config"]),
           "d4rl_ref": dl.ENVS[args.env].d4rl_ref, "episodes": episodes,
           "command": " ".join(["lab/offline/mopo_sb3.py"] + sys.argv[1:])}
    os.makedirs(res_dir, exist_ok=True)
    with open(os.path.join(res_dir, f"{args.env}-s{args.seed}.json"), "w") as f:
        json.dump(res, f, indent=1)
    summary(res_dir)
    print(f"{args.env} s{args.seed}: real {res['return_mean']:.1f} ± {res['return_std']:.1f} "
          f"(normalised {res['normalised']:.1f}, length {res['length_mean']:.0f}); model predicts "
          f"{res['model_return_mean']:.1f} (gap {100 * res['hacker_gap']:+.0f} %); train {train_cpu:.0f} CPU s")


if __name__ == "__main__":
    main()
