#!/usr/bin/env python3
"""Train the D4RL-like behaviour policies with stable-baselines3 SAC (run with .venv-torch).

D4RL made its hopper / walker2d / halfcheetah datasets from SAC runs: *medium* is a
policy stopped at about a third of the expert's return, *expert* the run trained as far
as it went, *medium-replay* the replay buffer of the medium run. This script does the
same in Gymnasium's MuJoCo v5 envs (terminate_when_unhealthy on, 1000-step time limit,
as the generator) and keeps what the datasets need:

* ``snap-<step>.safetensors`` every ``--snap-every`` env steps: the actor's weights
  (the only part the data generator runs, in numpy). Medium and expert are chosen
  among these afterwards (``eval_policies.py``), so no level has to be guessed while
  training.
* ``rec-<from>-<to>.npz``: every transition the behaviour policy collected, with the
  simulator state (``qpos``/``qvel`` before the step) that SB3's replay buffer does not
  keep, the action's log-density under the policy that sampled it, reward, terminal and
  timeout. Row i is env step i of the run, so "the replay buffer until the medium
  point" is rows [0, K).
* ``ckpt/``: model, replay buffer and ``state.json``, written every ``--ckpt-minutes``
  at the next episode end (so the recording always holds whole episodes). ``--resume``
  continues from there; a killed run loses only the steps after its last checkpoint
  (they are re-collected, with fresh random numbers, so a resumed run is not
  bit-identical to an uninterrupted one).

Runs on one thread (``torch.set_num_threads(1)``); run it under ``nice``.

    nice -n 10 .venv-torch/bin/python lab/datagen/train_policies.py \\
        --env hopper --seed 1 --steps 300000 --run runs/policies/hopper-sac-s1
    ... same command with --resume to continue
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the env table)

ENVS = dl.ENVS
MAX_EPISODE_STEPS = dl.MAX_EPISODE_STEPS


def make_env(env_key):
    """The generator's env (same id, kwargs and time limit), wrapped by the recorder."""
    e = ENVS[env_key]
    return Recorder(gym.make(e.gym_id, max_episode_steps=MAX_EPISODE_STEPS, **e.kwargs))


class Recorder(gym.Wrapper):
    """A gymnasium wrapper that keeps every transition with the simulator state.

    SB3's replay buffer holds observations only; the datasets need qpos (including the
    rootx that observations leave out) and qvel before each step. The callback fills
    ``logp`` for each recorded step. The env's behaviour is unchanged.
    """

    def __init__(self, env):
        super().__init__(env)
        self.u = env.unwrapped
        self.clear()
        self.obs = None

    def clear(self):
        self.rows = {k: [] for k in ("observations", "actions", "rewards", "terminals",
                                     "timeouts", "next_observations", "qpos", "qvel", "logp", "step")}

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.obs = obs
        return obs, info

    def step(self, action):
        r = self.rows
        r["qpos"].append(self.u.data.qpos.copy())
        r["qvel"].append(self.u.data.qvel.copy())
        r["observations"].append(np.asarray(self.obs, dtype=np.float32))
        r["actions"].append(np.asarray(action, dtype=np.float32))
        obs, rew, term, trunc, info = self.env.step(action)
        r["rewards"].append(float(rew))
        r["terminals"].append(bool(term))
        r["timeouts"].append(bool(trunc) and not bool(term))
        r["next_observations"].append(np.asarray(obs, dtype=np.float32))
        self.obs = obs
        return obs, rew, term, trunc, info

    def arrays(self, n=None):
        """The first n recorded rows (all by default) as arrays."""
        r = self.rows
        n = len(r["rewards"]) if n is None else n
        assert len(r["logp"]) >= n and len(r["step"]) >= n, (len(r["logp"]), n)
        return {"observations": np.asarray(r["observations"][:n], np.float32),
                "actions": np.asarray(r["actions"][:n], np.float32),
                "rewards": np.asarray(r["rewards"][:n], np.float32),
                "terminals": np.asarray(r["terminals"][:n], bool),
                "timeouts": np.asarray(r["timeouts"][:n], bool),
                "next_observations": np.asarray(r["next_observations"][:n], np.float32),
                "qpos": np.asarray(r["qpos"][:n], np.float64).reshape(n, -1),
                "qvel": np.asarray(r["qvel"][:n], np.float64).reshape(n, -1),
                "logp": np.asarray(r["logp"][:n], np.float64),
                "step": np.asarray(r["step"][:n], np.int64)}

    def drop(self, n):
        """Forget the first n rows (written to a chunk)."""
        for v in self.rows.values():
            del v[:n]

    def whole_episodes(self):
        """How many leading rows form whole episodes."""
        ends = [i for i, (a, b) in enumerate(zip(self.rows["terminals"], self.rows["timeouts"]))
                if a or b]
        return ends[-1] + 1 if ends else 0


def actor_tensors(model, vecnorm=None):
    """The acting part of the policy as named arrays (the layout policy_np.py reads).

    SAC: the actor's state dict (latent_pi.*, mu.*, log_std.*). PPO: the policy MLP,
    action_net and the state-independent log_std, plus the observation normaliser's
    running mean and variance (obs_rms.mean / obs_rms.var, float64) frozen at this step.
    """
    if hasattr(model, "actor"):
        sd = model.actor.state_dict()
    else:
        sd = {k: v for k, v in model.policy.state_dict().items()
              if k.startswith(("mlp_extractor.policy_net.", "action_net.")) or k == "log_std"}
    out = {k: np.ascontiguousarray(v.detach().cpu().numpy().astype(np.float32))
           for k, v in sd.items()}
    if vecnorm is not None:
        out["obs_rms.mean"] = np.ascontiguousarray(vecnorm.obs_rms.mean.astype(np.float64))
        out["obs_rms.var"] = np.ascontiguousarray(vecnorm.obs_rms.var.astype(np.float64))
    return out


def save_snapshot(model, path, meta, vecnorm=None):
    from safetensors.numpy import save_file

    tmp = path + ".tmp"
    if vecnorm is not None:
        meta = {**meta, "clip_obs": vecnorm.clip_obs, "obs_epsilon": vecnorm.epsilon}
    save_file(actor_tensors(model, vecnorm), tmp, metadata={k: str(v) for k, v in meta.items()})
    os.replace(tmp, path)


def build_callback(args, run, rec, state, vecnorm):
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback

    class Cb(BaseCallback):
        """Log-probs for the recorder, snapshots, periodic checkpoints.

        SAC checkpoints at an episode end (model, replay buffer and recording then agree
        exactly). PPO checkpoints at the start of a rollout (after the update on the
        previous one); the recording is written up to the last whole episode and the
        rows of the episode in progress stay in memory (a kill loses them; their step
        numbers are then missing from the recording, which the generator allows).
        """

        def _on_training_start(self):
            self.t_ckpt = time.time()
            self.t_start = time.time()
            self.ep_ret, self.rets = 0.0, []
            self.low = self.model.action_space.low.astype(np.float64)
            self.high = self.model.action_space.high.astype(np.float64)

        def _logp(self):
            m = self.model
            if args.algo == "ppo":
                # Gaussian log-density of the unclipped action (the env gets it clipped)
                return float(self.locals["log_probs"].reshape(-1)[0])
            act = self.locals["buffer_actions"]  # in [-1, 1] (SB3 scales before the env)
            if m.num_timesteps <= m.learning_starts:
                # uniform warm-up actions: exact density of U(low, high)
                return float(-np.sum(np.log(self.high - self.low)))
            with th.no_grad():
                obs = th.as_tensor(m._last_obs, dtype=th.float32)
                mean, log_std, _ = m.actor.get_action_dist_params(obs)
                dist = m.actor.action_dist.proba_distribution(mean, log_std)
                lp = dist.log_prob(th.as_tensor(act, dtype=th.float32)).item()
            # density of the env action (scaled from [-1, 1] to [low, high])
            return lp - float(np.sum(np.log((self.high - self.low) / 2.0)))

        def _ckpt(self):
            checkpoint(self.model, run, rec, state, time.time() - self.t_start, vecnorm)
            self.t_start = self.t_ckpt = time.time()
            last = self.rets[-10:]
            print(f"[{args.env}] step {state['steps']} ckpt; last {len(last)} train-episode "
                  f"returns mean {np.mean(last) if last else float('nan'):.1f}; "
                  f"wall {state['wall_s']:.0f}s ({state['steps_per_s']:.1f} steps/s)", flush=True)

        def _on_rollout_start(self):
            if args.algo == "ppo" and self.model.num_timesteps > state["steps"] and (
                    time.time() - self.t_ckpt >= 60 * args.ckpt_minutes):
                self._ckpt()

        def _on_step(self):
            n = self.model.num_timesteps
            rec.rows["logp"].append(self._logp())
            rec.rows["step"].append(n - 1)
            self.ep_ret += float(rec.rows["rewards"][-1])
            if n % args.snap_every == 0:
                save_snapshot(self.model, os.path.join(run, f"snap-{n:07d}.safetensors"),
                              {"env": args.env, "algo": args.algo, "step": n,
                               "seed": args.seed}, vecnorm)
            if self.locals["dones"][0]:
                self.rets.append(self.ep_ret)
                self.ep_ret = 0.0
                if args.algo == "sac" and (time.time() - self.t_ckpt >= 60 * args.ckpt_minutes
                                           or n >= args.steps):
                    self._ckpt()
            return True

    return Cb()


def checkpoint(model, run, rec, state, dt, vecnorm=None):
    """Recording chunk, model (+ replay buffer / normaliser), then state.json (the commit)."""
    ck = os.path.join(run, "ckpt")
    os.makedirs(ck, exist_ok=True)
    k = rec.whole_episodes()
    a = rec.arrays(k)
    if state["algo"] == "sac":
        assert k == len(rec.rows["rewards"]) and state["steps"] + k == model.num_timesteps
    if k:
        s0, s1 = int(a["step"][0]), int(a["step"][-1]) + 1
        chunk = os.path.join(run, f"rec-{s0:08d}-{s1:08d}.npz")
        np.savez(chunk + ".tmp.npz", **a)
        os.replace(chunk + ".tmp.npz", chunk)
    rec.drop(k)

    def put(name, save):
        tmp = os.path.join(ck, name.replace(".", ".tmp.", 1))
        save(tmp)
        os.replace(tmp, os.path.join(ck, name))

    put("model.zip", model.save)
    if state["algo"] == "sac":
        put("replay.pkl", model.save_replay_buffer)
    if vecnorm is not None:
        put("vecnormalize.pkl", vecnorm.save)
    n0, n1 = state["steps"], model.num_timesteps
    state["wall_s"] += dt
    state["steps_per_s"] = (n1 - n0) / max(dt, 1e-9)
    state["steps"] = n1
    with open(os.path.join(ck, "state.tmp.json"), "w") as f:
        json.dump(state, f, indent=1)
    os.replace(os.path.join(ck, "state.tmp.json"), os.path.join(ck, "state.json"))


def versions():
    import gymnasium
    import mujoco
    import stable_baselines3
    import torch
    return {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gymnasium.__version__, "mujoco": mujoco.__version__,
            "numpy": np.__version__}


PPO_KW = {}  # SB3's PPO defaults (n_steps 2048, batch 64, 10 epochs, lr 3e-4, tanh 64x64)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", choices=sorted(ENVS), required=True)
    ap.add_argument("--algo", choices=["sac", "ppo"], default="sac")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=300000, help="total env steps")
    ap.add_argument("--run", required=True, help="run directory (e.g. runs/policies/hopper-s1)")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--net", default=None,
                    help="hidden sizes (default: SAC 256,256; PPO 64,64 as SB3's defaults)")
    ap.add_argument("--learning-starts", type=int, default=10000, help="SAC only")
    ap.add_argument("--snap-every", type=int, default=10000)
    ap.add_argument("--ckpt-minutes", type=float, default=5.0)
    args = ap.parse_args(argv)

    import torch as th
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    th.set_num_threads(1)
    run = args.run
    st_path = os.path.join(run, "ckpt", "state.json")
    rec = make_env(args.env)
    env, vecnorm = rec, None
    if args.algo == "ppo":
        # PPO needs normalised observations/rewards on these envs; the recorder sits
        # inside, so the data keeps the raw observations
        env = DummyVecEnv([lambda: rec])
    if args.resume and os.path.exists(st_path):
        with open(st_path) as f:
            state = json.load(f)
        state["algo"] = state["algo"].lower()  # the first runs wrote "SAC"
        assert state["algo"] == args.algo, (state["algo"], args.algo)
        state.setdefault("hyperparameters", state.pop("sac_hyperparameters", None))
        for p in glob.glob(os.path.join(run, "*.tmp*")) + glob.glob(os.path.join(run, "ckpt", "*.tmp*")):
            os.remove(p)  # leftovers of a killed write
        for p in glob.glob(os.path.join(run, "rec-*.npz")):
            if int(os.path.basename(p).split("-")[2].split(".")[0]) > state["steps"]:
                os.remove(p)
        for p in glob.glob(os.path.join(run, "snap-*.safetensors")):
            if int(os.path.basename(p)[5:12]) > state["steps"]:
                os.remove(p)  # re-made by the resumed run
        if args.algo == "ppo":
            vecnorm = VecNormalize.load(os.path.join(run, "ckpt", "vecnormalize.pkl"), env)
            model = PPO.load(os.path.join(run, "ckpt", "model.zip"), env=vecnorm, device="cpu")
        else:
            model = SAC.load(os.path.join(run, "ckpt", "model.zip"), env=env, device="cpu")
            model.load_replay_buffer(os.path.join(run, "ckpt", "replay.pkl"))
        model._last_obs = None  # start a fresh episode (the recorder holds whole ones)
        assert model.num_timesteps == state["steps"], (model.num_timesteps, state["steps"])
        state["resumes"] = state.get("resumes", 0) + 1
        print(f"[{args.env}] resumed at step {state['steps']} ({state['wall_s']:.0f}s so far)",
              flush=True)
        reset = False
    else:
        if os.path.exists(st_path):
            sys.exit(f"{run} has a checkpoint: use --resume (or another --run)")
        os.makedirs(run, exist_ok=True)
        if args.algo == "ppo":
            net = [int(x) for x in (args.net or "64,64").split(",")]
            vecnorm = VecNormalize(env, norm_obs=True, norm_reward=True)
            model = PPO("MlpPolicy", vecnorm, seed=args.seed, device="cpu", verbose=0,
                        policy_kwargs={"net_arch": {"pi": net, "vf": net}}, **PPO_KW)
            hp = {"n_steps": model.n_steps, "batch_size": model.batch_size,
                  "n_epochs": model.n_epochs, "learning_rate": model.learning_rate,
                  "gamma": model.gamma, "gae_lambda": model.gae_lambda,
                  "clip_range": 0.2, "ent_coef": model.ent_coef,
                  "vec_normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0}}
        else:
            net = [int(x) for x in (args.net or "256,256").split(",")]
            model = SAC("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0,
                        buffer_size=max(args.steps, 1), learning_starts=args.learning_starts,
                        policy_kwargs={"net_arch": net})
            hp = {"learning_rate": model.learning_rate, "batch_size": model.batch_size,
                  "tau": model.tau, "gamma": model.gamma, "train_freq": 1,
                  "gradient_steps": 1, "ent_coef": "auto",
                  "learning_starts": args.learning_starts}
        state = {"env": args.env, "env_id": ENVS[args.env].gym_id,
                 "env_kwargs": dict(ENVS[args.env].kwargs),
                 "max_episode_steps": MAX_EPISODE_STEPS, "algo": args.algo, "seed": args.seed,
                 "net": net, "total_steps_target": args.steps, "steps": 0, "wall_s": 0.0,
                 "steps_per_s": 0.0, "versions": versions(), "argv": sys.argv[1:],
                 "hyperparameters": hp}
        reset = True
    todo = args.steps - model.num_timesteps
    if todo > 0:
        cb = build_callback(args, run, rec, state, vecnorm)
        model.learn(total_timesteps=todo, callback=cb, reset_num_timesteps=reset,
                    log_interval=None)
        if args.algo == "ppo":
            cb._ckpt()  # the last update is in the model; the partial episode is dropped
    print(f"[{args.env}] done: {state['steps']} steps, {state['wall_s']:.0f}s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
