#!/usr/bin/env python3
"""Model-free offline-RL references on the D4RL-like data, evaluated in real MuJoCo.

Trains d3rlpy 2.8.1's TD3+BC, IQL or BC on ``data/<env>-mixed-train-v2.hdf5`` (on the
CPU, one thread, checkpointed and resumable) and evaluates the final policy in the real
Gymnasium v5 env (default kwargs: terminate_when_unhealthy, 1000-step limit) for
``--episodes`` episodes with deterministic actions on the evaluation seeds
``--eval-seed-base + i`` (10_000 … 10_009 by default; no training or data seed uses
them). ``--method behaviour`` plays the data's behaviour policies (random, medium,
expert; numpy runner ``lab/datagen/policy_np.py``, deterministic) on the same seeds.

One JSON per (env, method, seed): ``docs/results/offline/references/<env>/<method>-s<seed>.json``
(behaviour policies: ``behaviour-<level>.json``). An existing result is not recomputed
(``--force`` to redo). Checkpoints and d3rlpy's logs go to ``runs/offline/<env>/<method>-s<seed>/``;
a killed run started again with the same command loads the last checkpoint and trains
the remaining updates.

    .venv-torch/bin/python lab/offline/references.py --env hopper --method td3bc --seed 0 --steps 40000
    .venv-torch/bin/python lab/offline/references.py --env hopper --method behaviour

Hyperparameters are d3rlpy's published reproduction settings for D4RL mujoco
(reproductions/offline/td3_plus_bc.py, iql.py at tag v2.8.1) and BCConfig's defaults,
fixed before any evaluation return was seen; only the number of updates is ours (CPU).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import datetime
import json
import platform
import shlex
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [os.path.join(ROOT, "lab"), os.path.join(ROOT, "lab", "datagen")]
import d4rl_like as dl  # noqa: E402  (the env table, D4RL's normalised score, sha256)
from d4rl_like import normalised, sha256  # noqa: E402

METHODS = ("td3bc", "iql", "bc", "behaviour")
LEVELS = ("random", "medium", "expert")
N_STEPS_PER_EPOCH = 1000


def rel(path):
    return os.path.relpath(path, ROOT)


def atomic_json(path, obj):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- data

def load_dataset(path):
    """d3rlpy MDPDataset of a D4RL v2 file (episodes end at terminals OR timeouts).

    As d3rlpy.datasets.get_d4rl builds it: observations, actions, rewards, terminals,
    timeouts; d3rlpy takes the next observation from the following row, so the last row
    of an episode cut by a timeout is not a transition (its next_observation is unused),
    and a terminal row's next observation is zero with terminal = 1. Where a row is
    both terminal and timeout (d3rlpy 2.8.1 asserts they never are), the terminal wins,
    as d3rlpy does after 2.8.1.
    """
    import h5py
    import d3rlpy

    with h5py.File(path, "r") as f:
        obs = f["observations"][()].astype(np.float32)
        act = f["actions"][()].astype(np.float32)
        rew = f["rewards"][()].astype(np.float32)
        term = f["terminals"][()].astype(bool)
        tout = f["timeouts"][()].astype(bool)
    both = int(np.sum(term & tout))
    tout = tout & ~term
    # a file whose last row ends no episode would lose that tail; say so
    tail = 0
    ends = np.flatnonzero(term | tout)
    if len(ends) and ends[-1] != len(term) - 1:
        tail = len(term) - 1 - int(ends[-1])
    ds = d3rlpy.dataset.MDPDataset(observations=obs, actions=act, rewards=rew,
                                   terminals=term.astype(np.float32),
                                   timeouts=tout.astype(np.float32))
    info = {"file": rel(path), "sha256": sha256(path), "rows": int(len(obs)),
            "episodes": len(ds.episodes), "terminal_episodes": int(term.sum()),
            "timeout_episodes": int(tout.sum()), "rows_terminal_and_timeout": both,
            "rows_after_last_episode_end": tail,
            "transitions": int(sum(e.transition_count for e in ds.episodes)),
            "obs_dim": int(obs.shape[1]), "act_dim": int(act.shape[1])}
    return ds, info


# ----------------------------------------------------------------------------- algos

def make_config(method, steps):
    """d3rlpy's reproduction settings (tag v2.8.1), exactly; returns (config, description)."""
    import d3rlpy

    if method == "td3bc":
        # reproductions/offline/td3_plus_bc.py
        cfg = d3rlpy.algos.TD3PlusBCConfig(
            actor_learning_rate=3e-4, critic_learning_rate=3e-4, batch_size=256,
            target_smoothing_sigma=0.2, target_smoothing_clip=0.5, alpha=2.5,
            update_actor_interval=2,
            observation_scaler=d3rlpy.preprocessing.StandardObservationScaler())
        desc = ("d3rlpy reproductions/offline/td3_plus_bc.py: TD3PlusBCConfig(actor_lr=3e-4, "
                "critic_lr=3e-4, batch 256, target_smoothing_sigma=0.2, clip=0.5, alpha=2.5, "
                "update_actor_interval=2, StandardObservationScaler)")
    elif method == "iql":
        # reproductions/offline/iql.py; its cosine schedule spans its whole run
        # (T_max = n_steps = 500 000); here it spans this run's --steps
        cfg = d3rlpy.algos.IQLConfig(
            actor_learning_rate=3e-4, critic_learning_rate=3e-4,
            actor_optim_factory=d3rlpy.optimizers.AdamFactory(
                lr_scheduler_factory=d3rlpy.optimizers.CosineAnnealingLRFactory(T_max=steps)),
            batch_size=256, weight_temp=3.0, max_weight=100.0, expectile=0.7,
            reward_scaler=d3rlpy.preprocessing.ReturnBasedRewardScaler(multiplier=1000.0))
        desc = ("d3rlpy reproductions/offline/iql.py: IQLConfig(actor_lr=3e-4, critic_lr=3e-4, "
                "actor Adam with CosineAnnealingLR(T_max = the run's updates; the reproduction's "
                "T_max equals its n_steps), batch 256, weight_temp=3.0, max_weight=100, "
                "expectile=0.7, ReturnBasedRewardScaler(multiplier=1000), no observation scaler)")
    elif method == "bc":
        # d3rlpy has no BC reproduction script: BCConfig's defaults
        cfg = d3rlpy.algos.BCConfig()
        desc = ("d3rlpy BCConfig() defaults: lr 1e-3, batch 100, deterministic policy, "
                "no scalers")
    else:
        raise ValueError(method)
    return cfg, desc


def train(args, run_dir):
    """Trains (or resumes) to args.steps updates; returns (algo, train record)."""
    import torch
    import d3rlpy

    torch.set_num_threads(args.threads)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass
    ds, data_info = load_dataset(args.data)
    cfg, desc = make_config(args.method, args.steps)
    os.makedirs(run_dir, exist_ok=True)
    ckpt = os.path.join(run_dir, "checkpoint.d3")
    state_path = os.path.join(run_dir, "state.json")
    state = {"steps_done": 0, "train_cpu_s": 0.0, "train_wall_s": 0.0, "segments": []}
    if os.path.exists(ckpt) and os.path.exists(state_path):
        with open(state_path) as f:
            state = json.load(f)
        if state.get("steps_target") not in (None, args.steps):
            # IQL's LR schedule depends on --steps; TD3+BC and BC have none, so their
            # target may change as long as no more updates than it have been done
            if args.method == "iql" or state["steps_done"] > args.steps:
                raise SystemExit(f"{run_dir} was started with --steps {state['steps_target']}"
                                 f", not {args.steps}; remove it or use the same --steps")
            print(f"{run_dir}: target {state['steps_target']} -> {args.steps} updates "
                  f"({args.method} has no step-dependent schedule)", flush=True)
            state.setdefault("retargeted", []).append(
                {"at": state["steps_done"], "from": state["steps_target"], "to": args.steps})
        algo = d3rlpy.load_learnable(ckpt, device="cpu:0")
        algo._grad_step = state["steps_done"]  # TD3+BC's actor-update interval counts it
        print(f"resuming {run_dir} at {state['steps_done']} / {args.steps} updates", flush=True)
    else:
        algo = cfg.create(device="cpu:0")
    state["steps_target"] = args.steps
    state["config"] = desc
    done = state["steps_done"]
    remaining = args.steps - done
    if remaining > 0:
        # batch sampling draws from numpy's global RNG: seed each segment by (seed, done)
        # so a resumed run does not replay the first segment's batches
        d3rlpy.seed(args.seed if done == 0 else args.seed * 1_000_003 + done)
        seg = {"from": done, "cpu0": time.process_time(), "wall0": time.time()}

        def save(algo_, epoch, total_step):
            step = done + total_step
            if step % args.save_every and step != args.steps:
                return
            cpu = time.process_time() - seg["cpu0"]
            wall = time.time() - seg["wall0"]
            algo_.save(ckpt + ".tmp")
            os.replace(ckpt + ".tmp", ckpt)
            st = dict(state, steps_done=step,
                      train_cpu_s=state["train_cpu_s"] + cpu,
                      train_wall_s=state["train_wall_s"] + wall,
                      segments=state["segments"] + [{"from": seg["from"], "to": step,
                                                     "cpu_s": round(cpu, 1),
                                                     "wall_s": round(wall, 1)}])
            atomic_json(state_path, st)
            print(f"{args.env} {args.method} s{args.seed}: {step} / {args.steps} updates, "
                  f"{st['train_cpu_s']:.0f} CPU s, {st['train_wall_s']:.0f} wall s "
                  f"({step / max(st['train_cpu_s'], 1e-9):.0f} updates per CPU s)", flush=True)

        algo.fit(ds, n_steps=remaining, n_steps_per_epoch=N_STEPS_PER_EPOCH,
                 experiment_name=f"{args.method}-s{args.seed}-from{done}",
                 logger_adapter=d3rlpy.logging.FileAdapterFactory(
                     root_dir=os.path.join(run_dir, "d3rlpy_logs")),
                 show_progress=False, save_interval=10 ** 9, epoch_callback=save)
        with open(state_path) as f:
            state = json.load(f)
    assert state["steps_done"] == args.steps, state
    rec = {"updates": args.steps, "config": desc,
           "train_cpu_s": round(state["train_cpu_s"], 1),
           "train_wall_s": round(state["train_wall_s"], 1),
           "segments": state["segments"], "resumed": len(state["segments"]) > 1,
           "retargeted": state.get("retargeted", []),
           "dataset": data_info}
    return algo, rec


# ----------------------------------------------------------------------------- eval

def evaluate(env_key, act_fn, episodes, seed_base):
    """Deterministic episodes in the real env, reset seeds seed_base + i."""
    import gymnasium as gym

    env = gym.make(dl.ENVS[env_key].gym_id)  # default kwargs: terminate_when_unhealthy, 1000 steps
    lo, hi = env.action_space.low, env.action_space.high
    cpu0, wall0 = time.process_time(), time.time()
    rets, lens = [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed_base + i)
        ret, n, done = 0.0, 0, False
        while not done:
            a = np.clip(np.asarray(act_fn(obs), dtype=np.float32), lo, hi)
            obs, r, term, trunc, _ = env.step(a)
            ret += float(r)
            n += 1
            done = term or trunc
        rets.append(round(ret, 3))
        lens.append(n)
    env.close()
    rets_a = np.array(rets)
    return {"env_id": dl.ENVS[env_key].gym_id, "env_kwargs": "default (terminate_when_unhealthy=True, "
                                                   "max_episode_steps=1000)",
            "episodes": episodes, "seeds": [seed_base + i for i in range(episodes)],
            "deterministic": True, "returns": rets, "lengths": lens,
            "return_mean": round(float(rets_a.mean()), 2),
            "return_std": round(float(rets_a.std()), 2),
            "normalised_mean": round(normalised(env_key, float(rets_a.mean())), 2),
            "normalised_std": round(float(np.std([normalised(env_key, r) for r in rets])), 2),
            "length_mean": float(np.mean(lens)),
            "eval_cpu_s": round(time.process_time() - cpu0, 1),
            "eval_wall_s": round(time.time() - wall0, 1)}


def versions():
    out = {"python": platform.python_version()}
    for mod in ("d3rlpy", "torch", "gymnasium", "mujoco", "numpy", "h5py"):
        try:
            out[mod] = __import__(mod).__version__
        except Exception:  # noqa: BLE001
            pass
    return out


def base_record(args, method):
    return {"env": args.env, "method": method,
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "command": " ".join(shlex.quote(a) for a in
                                [".venv-torch/bin/python", rel(os.path.abspath(sys.argv[0]))]
                                + sys.argv[1:]),
            "normalisation": "100 (R - R_random) / (R_expert - R_random), D4RL's reference "
                             f"returns {dl.ENVS[args.env].d4rl_ref} (data/README.md)",
            "host": {"cpus": os.cpu_count(), "threads": args.threads,
                     "nice": os.nice(0), "load_avg": [round(x, 2) for x in os.getloadavg()]}}


def run_behaviour(args):
    from policy_np import load_policy

    for level in LEVELS:
        out = os.path.join(args.out_root, args.env, f"behaviour-{level}.json")
        if os.path.exists(out) and not args.force:
            print(f"{rel(out)} exists, skipped", flush=True)
            continue
        path = os.path.join(ROOT, "data", "policies", f"{args.env}-{level}.safetensors")
        pol = load_policy(path)
        rec = base_record(args, f"behaviour-{level}")
        rec.update({"seed": None, "policy": {"file": rel(path), "sha256": sha256(path),
                                             "algo": pol.meta.get("algo"),
                                             "runner": "lab/datagen/policy_np.py, deterministic"},
                    "updates": None, "train_cpu_s": None})
        rec["eval"] = evaluate(args.env, lambda o: pol.act(o, None, deterministic=True)[0],
                               args.episodes, args.eval_seed_base)
        rec["versions"] = versions()
        atomic_json(out, rec)
        e = rec["eval"]
        print(f"{args.env} behaviour-{level}: {e['return_mean']:.1f} ± {e['return_std']:.1f} "
              f"(normalised {e['normalised_mean']:.1f}), len {e['length_mean']:.0f} -> {rel(out)}",
              flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", choices=sorted(dl.ENVS), required=True)
    ap.add_argument("--method", choices=METHODS, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=100_000,
                    help="gradient updates (default 100000, the CPU budget; d3rlpy's "
                         "reproductions use 500000)")
    ap.add_argument("--save-every", type=int, default=2000, help="checkpoint interval (updates)")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--eval-seed-base", type=int, default=10_000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--data", default=None, help="default data/<env>-mixed-train-v2.hdf5")
    ap.add_argument("--run-root", default=os.path.join(ROOT, "runs", "offline"))
    ap.add_argument("--out-root", default=os.path.join(ROOT, "docs", "results", "offline",
                                                       "references"))
    ap.add_argument("--force", action="store_true", help="recompute an existing result")
    args = ap.parse_args(argv)
    if args.data is None:
        args.data = os.path.join(ROOT, "data", f"{args.env}-mixed-train-v2.hdf5")
    if args.method == "behaviour":
        run_behaviour(args)
        return 0
    if args.steps % N_STEPS_PER_EPOCH or args.save_every % N_STEPS_PER_EPOCH:
        ap.error(f"--steps and --save-every must be multiples of {N_STEPS_PER_EPOCH}")
    out = os.path.join(args.out_root, args.env, f"{args.method}-s{args.seed}.json")
    if os.path.exists(out) and not args.force:
        with open(out) as f:
            old = json.load(f)
        if old.get("updates") == args.steps:
            print(f"{rel(out)} exists ({args.steps} updates), skipped", flush=True)
            return 0
        if not args.force:
            raise SystemExit(f"{rel(out)} exists with {old.get('updates')} updates, not "
                             f"{args.steps}; --force to replace it")
    run_dir = os.path.join(args.run_root, args.env, f"{args.method}-s{args.seed}")
    if args.force and os.path.exists(os.path.join(run_dir, "state.json")):
        with open(os.path.join(run_dir, "state.json")) as f:
            if json.load(f).get("steps_target") != args.steps:
                raise SystemExit(f"remove {run_dir} first (another --steps)")
    algo, trec = train(args, run_dir)
    rec = base_record(args, args.method)
    rec["seed"] = args.seed
    rec.update(trec)
    rec["eval"] = evaluate(args.env, lambda o: algo.predict(
        np.asarray(o, dtype=np.float32)[None])[0], args.episodes, args.eval_seed_base)
    rec["versions"] = versions()
    atomic_json(out, rec)
    e = rec["eval"]
    print(f"{args.env} {args.method} s{args.seed} ({args.steps} updates, {trec['train_cpu_s']:.0f} "
          f"CPU s): {e['return_mean']:.1f} ± {e['return_std']:.1f} (normalised "
          f"{e['normalised_mean']:.1f}), len {e['length_mean']:.0f} -> {rel(out)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
