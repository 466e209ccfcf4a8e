#!/usr/bin/env python3
"""An offline policy (`rlsysid offline`'s, data/policies/ format) in real MuJoCo, beside
the model's own estimate of it, in the references' format.

Plays the policy deterministically in the real Gymnasium v5 env (default kwargs:
terminate_when_unhealthy, 1000-step limit) on reset seeds ``--seed-base + i`` — the
references' evaluation seeds 10 000 … 10 009 by default; ``--seed-base 20000`` is the
development set every choice of the learner's defaults was checked on, so that the
evaluation seeds judge them without having chosen them. From the same start states (the
real episodes, written as a D4RL file) ``rlsysid simulate`` gives the model-predicted
return: the hacker gap, in the ensemble mean and as the mean of the members' own
returns (``model_estimate_members``, the estimate quoted in docs). Along the real trajectories, each step's ensemble disagreement u
(the learner's penalty, as `rlsysid_core::control::simulate` defines it) is ranked against
the ensemble mean's real one-step error ‖ŝ′ − s′‖ (Spearman): whether the penalty points
where the model is wrong.

One JSON per (env, method, seed) beside the references:
``docs/results/offline/references/<env>/<method>-s<seed>.json`` (``--seed-base`` other than
10 000: ``<method>-s<seed>-dev<base>.json``), so ``summary.py`` tables them together.

    .venv-torch/bin/python lab/offline/evaluate.py --env hopper --run runs/offline/rlsysid/hopper-s0
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [HERE, os.path.join(ROOT, "lab"), os.path.join(ROOT, "lab", "datagen")]
import d4rl_like as dl  # noqa: E402
from policy_np import load_policy  # noqa: E402
from references import atomic_json, base_record, rel, versions  # noqa: E402
from d4rl_like import normalised, sha256  # noqa: E402


def real_episodes(env_key, pol, episodes, seed_base):
    """Deterministic real episodes on reset seeds seed_base + i: the evaluation record and
    the per-step columns (D4RL names, qpos/qvel of each step's first state)."""
    import gymnasium as gym
    import time

    env = gym.make(dl.ENVS[env_key].gym_id)
    lo, hi = env.action_space.low, env.action_space.high
    cpu0 = time.process_time()
    rows, rets, lens = {}, [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed_base + i)
        ret, n = 0.0, 0
        while True:
            a = np.clip(pol.act(obs, None, deterministic=True)[0], lo, hi).astype(np.float32)
            q, v = env.unwrapped.data.qpos.copy(), env.unwrapped.data.qvel.copy()
            nobs, r, term, trunc, _ = env.step(a)
            for k, x in (("observations", obs), ("actions", a), ("rewards", r), ("terminals", term),
                         ("timeouts", trunc and not term), ("next_observations", nobs), ("qpos", q),
                         ("qvel", v), ("logp", 0.0), ("next_qpos", env.unwrapped.data.qpos.copy()),
                         ("next_qvel", env.unwrapped.data.qvel.copy())):
                rows.setdefault(k, []).append(x)
            obs, ret, n = nobs, ret + float(r), n + 1
            if term or trunc:
                break
        rets.append(round(ret, 3))
        lens.append(n)
    env.close()
    r = np.array(rets)
    ev = {"env_id": dl.ENVS[env_key].gym_id,
          "env_kwargs": "default (terminate_when_unhealthy=True, max_episode_steps=1000)",
          "episodes": episodes, "seeds": [seed_base + i for i in range(episodes)], "deterministic": True,
          "returns": rets, "lengths": lens, "return_mean": round(float(r.mean()), 2),
          "return_std": round(float(r.std()), 2),
          "normalised_mean": round(normalised(env_key, float(r.mean())), 2),
          "normalised_std": round(float(np.std([normalised(env_key, x) for x in rets])), 2),
          "length_mean": float(np.mean(lens)), "eval_cpu_s": round(time.process_time() - cpu0, 1)}
    return ev, rows


def write_d4rl(env_key, rows, path):
    """The real episodes as a D4RL v2 file (what `rlsysid simulate --data` reads)."""
    import h5py

    cols = {k: v for k, v in rows.items() if not k.startswith("next_q")}
    cols["code"] = [0] * len(cols["rewards"])
    arrays = dl.d4rl_arrays(cols, "infos/code", "code")
    e = dl.ENVS[env_key]
    with h5py.File(path, "w") as f:
        for k, v in arrays.items():
            f.create_dataset(k, data=v)
        f.attrs.update({"env_name": e.name, "env_id": e.gym_id, "dt": e.dt, "terminate_when_unhealthy": True})


def model_estimate(binary, model, policy, data, episodes):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "sim.json")
        subprocess.run([binary, "simulate", "--model", model, "--policy", policy, "--data", data,
                        "--episodes", str(episodes), "--json", out], check=True, stdout=subprocess.DEVNULL)
        sim = json.load(open(out))
    eps = sim["policies"][0]["episodes"]
    rets = [r["return"] for r in eps]
    return {"model": rel(model), "returns": [round(x, 3) for x in rets],
            "lengths": [r["length"] for r in eps], "return_mean": round(float(np.mean(rets)), 2)}


def members_estimate(model_path, policy_path, rows, lengths):
    """The members' own estimates from the same start states: each member of the ensemble
    drives the policy alone (``rlsysid.simulate`` on one member), and the estimate is the
    mean over members and episodes — the policy's expected return over the ensemble, each
    member one plausible dynamics. The ensemble mean (``model_estimate``) is a smoother
    system than any member: averaging their next states averages their falls away. Chosen
    as the estimate to quote on the development records (docs/results/offline/scored-dev/),
    where it was nearer the real return on Hopper and HalfCheetah."""
    import rlsysid

    ens = rlsysid.load(model_path)
    members = ens.members if hasattr(ens, "members") else [ens]
    policy = rlsysid.Policy.read(policy_path)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(int)
    q = np.asarray(rows["qpos"], dtype=np.float32)
    v = np.asarray(rows["qvel"], dtype=np.float32)
    by_member = [[round(float(rlsysid.simulate(m, policy, q[s], v[s])["return"]), 3) for s in starts]
                 for m in members]
    return {"model": rel(model_path), "returns_by_member": by_member,
            "return_mean": round(float(np.mean(by_member)), 2)}


def spearman(a, b):
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


def uncertainty_vs_error(model_path, rows):
    """Spearman rank correlation of the members' disagreement u with the real one-step
    error of their mean, along the real steps."""
    import rlsysid

    ens = rlsysid.load(model_path)
    members = ens.members if hasattr(ens, "members") else [ens]
    if len(members) < 2:
        return {"steps": len(rows["actions"]), "spearman_u_vs_error": None, "u_mean": 0.0,
                "error_mean": None, "note": "one model: no disagreement"}
    q, v, a = (np.asarray(rows[k], dtype=np.float32) for k in ("qpos", "qvel", "actions"))
    nq_true = np.asarray(rows["next_qpos"], dtype=np.float64)
    nv_true = np.asarray(rows["next_qvel"], dtype=np.float64)
    preds = []
    for m in members:
        pq, pv = zip(*(m.step(q[i], v[i], a[i]) for i in range(len(a))))
        preds.append(np.concatenate([np.array(pq), np.array(pv)], axis=1).astype(np.float64))
    p = np.stack(preds)  # members × steps × vars
    u = np.sqrt(p.var(axis=0).sum(axis=1))
    err = np.linalg.norm(p.mean(axis=0) - np.concatenate([nq_true, nv_true], axis=1), axis=1)
    return {"steps": int(len(u)), "spearman_u_vs_error": round(spearman(u, err), 3),
            "u_mean": round(float(u.mean()), 4), "error_mean": round(float(err.mean()), 4)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", choices=sorted(dl.ENVS), required=True)
    ap.add_argument("--run", required=True, help="an `rlsysid offline` run folder")
    ap.add_argument("--policy", default="policy.safetensors", help="file in the run folder")
    ap.add_argument("--method", default="rlsysid-offline")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed-base", type=int, default=10_000)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "rlsysid"))
    ap.add_argument("--out-root", default=os.path.join(ROOT, "docs", "results", "offline", "references"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--record", metavar="FILE", help="also keep the real episodes here, as a D4RL v2 file "
                    "(what lab/experiments/fall_calls.py --data reads)")
    args = ap.parse_args()
    cfg = json.load(open(os.path.join(args.run, "config.json")))
    if cfg.get("kind") != "offline-policy-run":
        ap.error(f"{args.run} is not an `rlsysid offline` run folder")
    if dl.ENVS[args.env].name != cfg["env"]:
        ap.error(f"--env {args.env}, and the run's policy is one of {cfg['env']}")
    seed = cfg["settings"]["seed"]
    policy = os.path.join(args.run, args.policy)
    pol = load_policy(policy)
    metrics = [json.loads(line) for line in open(os.path.join(args.run, "metrics.jsonl")) if line.strip()]
    rec = base_record(args, args.method)
    rec.update({"seed": seed, "updates": cfg["settings"]["updates"],
                "train_cpu_s": metrics[-1]["cpu_s"] if metrics else None,
                "policy": {"file": rel(policy), "sha256": sha256(policy), "algo": pol.meta.get("algo"),
                           "selected_at_update": int(pol.meta.get("updates", 0)),
                           "runner": "lab/datagen/policy_np.py, deterministic"},
                "settings": cfg["settings"], "inputs": cfg["inputs"],
                "model_scores_during_training": [{"update": m["update"], **m["model"]} for m in metrics]})
    rec["eval"], rows = real_episodes(args.env, pol, args.episodes, args.seed_base)
    model = os.path.join(ROOT, cfg["inputs"]["model"]["path"]) if not os.path.isabs(cfg["inputs"]["model"]["path"]) \
        else cfg["inputs"]["model"]["path"]
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "real.hdf5")
        write_d4rl(args.env, rows, data)
        est = model_estimate(args.binary, model, policy, data, args.episodes)
        if args.record:
            os.makedirs(os.path.dirname(os.path.abspath(args.record)), exist_ok=True)
            shutil.copyfile(data, args.record + ".tmp")
            os.replace(args.record + ".tmp", args.record)
    real_mean = rec["eval"]["return_mean"]
    est["hacker_gap"] = round((est["return_mean"] - real_mean) / max(abs(real_mean), 1e-9), 3)
    rec["model_estimate"] = est
    mem = members_estimate(model, policy, rows, rec["eval"]["lengths"])
    mem["hacker_gap"] = round((mem["return_mean"] - real_mean) / max(abs(real_mean), 1e-9), 3)
    rec["model_estimate_members"] = mem
    rec["uncertainty"] = uncertainty_vs_error(model, rows)
    rec["versions"] = versions()
    suffix = "" if args.seed_base == 10_000 else f"-dev{args.seed_base}"
    out = os.path.join(args.out_root, args.env, f"{args.method}-s{seed}{suffix}.json")
    atomic_json(out, rec)
    e = rec["eval"]
    print(f"{args.env} {args.method} s{seed}{suffix}: real {e['return_mean']:.1f} ± {e['return_std']:.1f} "
          f"(normalised {e['normalised_mean']:.1f}, len {e['length_mean']:.0f}); model {est['return_mean']:.1f} "
          f"(gap {100 * est['hacker_gap']:+.0f} %), members' mean {mem['return_mean']:.1f} "
          f"(gap {100 * mem['hacker_gap']:+.0f} %); spearman(u, error) {rec['uncertainty']['spearman_u_vs_error']} "
          f"-> {rel(out)}", flush=True)


if __name__ == "__main__":
    main()
