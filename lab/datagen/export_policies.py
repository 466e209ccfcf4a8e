#!/usr/bin/env python3
"""Export one training snapshot as a committed policy file, checked against SB3 (.venv-torch).

The generator runs the policies in numpy (policy_np.py) because its venv has no
PyTorch. This step is where that is checked, by hand where PyTorch is installed: the
snapshot's weights are loaded into a fresh stable-baselines3 model of the run's
architecture, and on observations from the run's own recording (plus perturbed ones)
the numpy runner must give SB3's deterministic actions, Gaussian mean and std, and
log-probabilities of the recorded actions (the first three to 1e-5, max abs difference;
the log-probabilities to 1e-4 relative to max(1, |log pi|), and for SAC only on rows
whose actions are all inside |a| < 0.99, since SAC's inverse tanh near the action
bounds amplifies the float32 rounding of the action), or nothing is written.

    .venv-torch/bin/python lab/datagen/export_policies.py --run runs/policies/hopper-ppo-s1 \\
        --step 200000 --level medium --out data/policies/hopper-medium.safetensors \\
        --eval '{"return_mean": ...}'

``--step 0`` exports the run's untrained policy (the random level), re-made from its
seed.

The output holds the same tensors plus metadata: env, level, algo, step, seed, net,
hyperparameters, the training command, library versions and (``--eval``) the return.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from policy_np import load_policy, read_safetensors  # noqa: E402
from train_policies import actor_tensors, make_env, save_snapshot  # noqa: E402

TOL = 1e-5  # actions, Gaussian mean and std (max abs difference)
LOGP_TOL = 1e-4  # log-probabilities, relative to max(1, |log pi|)


def recorded_obs(run, n, rng):
    """n observations and actions from the run's recording (and perturbed copies)."""
    obs, act = [], []
    for p in sorted(glob.glob(os.path.join(run, "rec-*.npz"))):
        z = np.load(p)
        obs.append(z["observations"])
        act.append(z["actions"])
    obs, act = np.concatenate(obs), np.concatenate(act)
    idx = rng.choice(len(obs), size=min(n, len(obs)), replace=False)
    o, a = obs[idx].astype(np.float32), act[idx].astype(np.float32)
    o2 = (o + rng.normal(0, 0.1, o.shape) * (np.abs(o) + 0.1)).astype(np.float32)
    return np.concatenate([o, o2]), np.concatenate([a, a])


def sb3_outputs(state, tensors, obs, act):
    """SB3's deterministic action, Gaussian mean/std and log pi(act|obs)."""
    import torch as th
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    th.set_num_threads(1)
    env = make_env(state["env"])
    net = state["net"]
    T = {k: th.as_tensor(v) for k, v in tensors.items()}
    if state["algo"] == "sac":
        m = SAC("MlpPolicy", env, device="cpu", buffer_size=1, policy_kwargs={"net_arch": net})
        m.actor.load_state_dict({k: v.float() for k, v in T.items()})
        o = th.as_tensor(obs)
        with th.no_grad():
            mean, log_std, _ = m.actor.get_action_dist_params(o)
            dist = m.actor.action_dist.proba_distribution(mean, log_std)
            lp = dist.log_prob(th.as_tensor(act)).numpy()
        det, _ = m.predict(obs, deterministic=True)
        return det, mean.numpy(), log_std.exp().numpy(), lp
    venv = DummyVecEnv([lambda: env])
    vn = VecNormalize(venv, norm_obs=True, norm_reward=True, training=False)
    vn.obs_rms.mean = tensors["obs_rms.mean"].astype(np.float64)
    vn.obs_rms.var = tensors["obs_rms.var"].astype(np.float64)
    m = PPO("MlpPolicy", vn, device="cpu", policy_kwargs={"net_arch": {"pi": net, "vf": net}})
    sd = m.policy.state_dict()
    for k, v in T.items():
        if k in sd:
            sd[k] = v.float()
    m.policy.load_state_dict(sd)
    no = vn.normalize_obs(obs.astype(np.float64)).astype(np.float32)
    with th.no_grad():
        d = m.policy.get_distribution(th.as_tensor(no))
        mean = d.distribution.mean.numpy()
        std = d.distribution.stddev.numpy()
        lp = d.log_prob(th.as_tensor(act)).numpy()
    det, _ = m.predict(no, deterministic=True)
    return det, mean, std, lp


def untrained_snapshot(state, path):
    """The run's initial policy (SB3 model built with the run's seed and net): random level.

    PPO's observation normaliser starts at mean 0, variance 1 (what the untrained policy
    saw on its first step).
    """
    import torch as th
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    th.set_num_threads(1)
    env = make_env(state["env"])
    if state["algo"] == "sac":
        m = SAC("MlpPolicy", env, seed=state["seed"], device="cpu", buffer_size=1,
                policy_kwargs={"net_arch": state["net"]})
        vn = None
    else:
        vn = VecNormalize(DummyVecEnv([lambda: env]), norm_obs=True, norm_reward=True)
        m = PPO("MlpPolicy", vn, seed=state["seed"], device="cpu",
                policy_kwargs={"net_arch": {"pi": state["net"], "vf": state["net"]}})
    save_snapshot(m, path, {"env": state["env"], "algo": state["algo"], "step": 0,
                            "seed": state["seed"]}, vn)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--step", type=int, required=True)
    ap.add_argument("--level", required=True, choices=["random", "medium", "expert"])
    ap.add_argument("--out", required=True)
    ap.add_argument("--eval", default="{}", help="JSON of eval_policies.py's line for it")
    ap.add_argument("--n", type=int, default=1000)
    args = ap.parse_args(argv)

    with open(os.path.join(args.run, "ckpt", "state.json")) as f:
        state = json.load(f)
    state["algo"] = state["algo"].lower()  # the first runs wrote "SAC"
    state.setdefault("hyperparameters", state.get("sac_hyperparameters"))
    snap = os.path.join(args.run, f"snap-{args.step:07d}.safetensors")
    if args.step == 0 and not os.path.exists(snap):
        untrained_snapshot(state, snap)
    tensors, meta = read_safetensors(snap)
    tensors = {k: (v if k.startswith("obs_rms") else v.astype(np.float32))
               for k, v in tensors.items()}
    obs, act = recorded_obs(args.run, args.n, np.random.default_rng(0))
    det, mean, std, lp = sb3_outputs(state, tensors, obs, act)

    pol = load_policy(snap)
    n_mean, n_logstd = pol.dist(obs)
    n_det = np.stack([pol.act(o, deterministic=True)[0] for o in obs])
    keep = np.ones(len(obs), bool)
    if state["algo"] == "sac":
        n_lp = pol.log_prob(obs, act)
        # SAC's log-density inverts tanh: at |a| -> 1 float32 rounding of a is amplified
        # without bound (d atanh/da = 1/(1-a^2)), so compare where |a| < 0.99, to LOGP_TOL
        keep = np.abs(act).max(axis=1) < 0.99
    else:
        n_lp = pol._logp(act.astype(np.float64), n_mean, n_logstd)
    errs = {"action": float(np.abs(n_det - det).max()),
            "mean": float(np.abs(n_mean - mean).max()),
            "std": float(np.abs(np.exp(n_logstd) - std).max()),
            "log_prob_rel": float((np.abs(n_lp - lp) / np.maximum(1.0, np.abs(lp)))[keep].max()),
            "log_prob_rows": int(keep.sum())}
    print(json.dumps({"snapshot": snap, "rows": len(obs), "max_abs_diff": errs}))
    bad = {k: v for k, v in errs.items()
           if k not in ("log_prob_rows", "log_prob_rel") and not v <= TOL}
    if not errs["log_prob_rel"] <= LOGP_TOL:
        bad["log_prob_rel"] = errs["log_prob_rel"]
    if bad:
        sys.exit(f"export_policies: numpy runner differs from SB3 by more than {TOL}: {bad}")

    from safetensors.numpy import save_file

    out_meta = {"format": "rlsysid behaviour policy (SB3 actor weights; run by "
                          "lab/datagen/policy_np.py)",
                "env": state["env"], "env_id": state["env_id"],
                "env_kwargs": json.dumps(state["env_kwargs"]),
                "level": args.level, "algo": state["algo"], "step": str(args.step),
                "seed": str(state["seed"]), "net": json.dumps(state["net"]),
                "hyperparameters": json.dumps(state["hyperparameters"]),
                "train_command": "lab/datagen/train_policies.py " + " ".join(state["argv"]),
                "versions": json.dumps(state["versions"]),
                "eval": args.eval, "export_check_max_abs_diff": json.dumps(errs)}
    for k in ("clip_obs", "obs_epsilon"):
        if k in meta:
            out_meta[k] = meta[k]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    save_file({k: np.ascontiguousarray(v) for k, v in tensors.items()}, args.out,
              metadata=out_meta)
    print(f"wrote {args.out} ({os.path.getsize(args.out)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
