"""D4RL-like levels for the generator: trained behaviour policies and the medium replay.

D4RL's hopper / walker2d / halfcheetah datasets are rollouts of SAC policies at several
skill levels. ``generate.py --levels ...`` makes the same here from the committed policy
files (``data/policies/<env>-<level>.safetensors``, run in numpy by policy_np.py):

    random         the untrained policy of the training run (its initial weights)
    medium         a snapshot at about a third of the expert's return (see data/README.md)
    expert         the last / best snapshot of the training run
    medium-replay  what the medium run's behaviour policy collected until the medium
                   snapshot (the training recording, train_policies.py's rec-*.npz, or
                   the committed replay file data/policies/<env>-medium-replay.npz)

Each level gets about ``steps / len(levels)`` rows of whole episodes (the file's
``--steps`` is a minimum, as for the scripted policies). Actions are SAMPLED from the
policy (as D4RL recorded them) and ``infos/action_log_probs`` is the policy's
log-density of the recorded action (SAC: of the tanh-squashed action; PPO: of the
unclipped Gaussian action, clipping ignored). Medium-replay episodes are re-simulated
from their recorded initial state and actions and must reproduce the recorded states
(to 1e-9), which also checks the recording itself.

Rows carry the level in ``infos/level`` (int8, codes in its attribute ``codes``); the
root attribute ``levels`` (JSON) gives per level: policy file, episodes, rows, mean
return, D4RL normalised score and mean rootx gain; ``metadata/episode_policies`` has
one entry per episode (start row, length, end, reset seed, level, return, rootx gain).
"""

from __future__ import annotations

import glob
import json
import os
import sys

import numpy as np

from policy_np import load_policy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
import d4rl_like as dl  # noqa: E402  (the levels, the D4RL score, the D4RL layout)
from d4rl_like import LEVELS, normalised  # noqa: E402

POLICY_DIR = os.path.normpath(os.path.join(HERE, "..", "..", "data", "policies"))
LEVEL_CODES = {k: i for i, k in enumerate(LEVELS)}
# every fifth recorded medium-replay episode (index % 5 == 4) is kept for test files,
# the others for train files, so the two never share an episode
REPLAY_TEST_EVERY = 5


def policy_file(env_key, level, policy_dir=POLICY_DIR):
    return os.path.join(policy_dir, f"{env_key}-{level}.safetensors")


def load_replay(source):
    """Whole recorded episodes of the medium run (list of dicts of arrays).

    ``source`` is a training run directory (its rec-*.npz chunks; rows past the
    medium step are cut using the ``replay_until`` in data/policies/<env>-medium's
    metadata by the caller) or a committed replay .npz (episodes stored compactly:
    first state, actions, log-probs, training step of each row).
    """
    if os.path.isdir(source):
        parts = []
        for p in sorted(glob.glob(os.path.join(source, "rec-*.npz")),
                        key=lambda p: int(os.path.basename(p).split("-")[1])):
            z = dict(np.load(p))
            if "step" not in z:  # chunks written before the step column: contiguous rows
                s0 = int(os.path.basename(p).split("-")[1])
                z["step"] = np.arange(s0, s0 + len(z["rewards"]))
            parts.append(z)
        cat = {k: np.concatenate([z[k] for z in parts]) for k in parts[0]}
        ends = np.flatnonzero(cat["terminals"] | cat["timeouts"])
        eps, start = [], 0
        for e in ends:
            eps.append({"qpos0": cat["qpos"][start], "qvel0": cat["qvel"][start],
                        "actions": cat["actions"][start:e + 1],
                        "logp": cat["logp"][start:e + 1],
                        "step": cat["step"][start:e + 1],
                        "qpos": cat["qpos"][start:e + 1], "qvel": cat["qvel"][start:e + 1]})
            start = e + 1
        return eps
    z = np.load(source)
    off = z["offsets"]
    return [{"qpos0": z["qpos0"][i], "qvel0": z["qvel0"][i],
             "actions": z["actions"][off[i]:off[i + 1]], "logp": z["logp"][off[i]:off[i + 1]],
             "step": z["step"][off[i]:off[i + 1]], "split": str(z["split"][i]),
             "index": int(z["index"][i])} for i in range(len(off) - 1)]


def subsample_replay(eps, train_rows, test_rows, seed):
    """A random subset of whole recorded episodes: >= train_rows rows for train files,
    >= test_rows for test files (taken from the test pool of the index rule), in
    recording order. This is what data/policies/<env>-medium-replay.npz holds, so the
    committed files can be regenerated without the (large, uncommitted) recording."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 12]))
    out = []
    for split, rows in (("train", train_rows), ("test", test_rows)):
        pool = [i for i in range(len(eps))
                if (i % REPLAY_TEST_EVERY == REPLAY_TEST_EVERY - 1) == (split == "test")]
        got = 0
        for i in rng.permutation(pool):
            if got >= rows:
                break
            out.append((int(i), split))
            got += len(eps[i]["actions"])
    out.sort()
    return [{**eps[i], "split": split, "index": i} for i, split in out]


def save_replay(path, eps):
    """The compact committed replay: per episode first state, actions, log-probs, steps."""
    off = np.concatenate([[0], np.cumsum([len(e["actions"]) for e in eps])])
    np.savez_compressed(path, offsets=off.astype(np.int64),
                        qpos0=np.stack([e["qpos0"] for e in eps]),
                        qvel0=np.stack([e["qvel0"] for e in eps]),
                        actions=np.concatenate([e["actions"] for e in eps]).astype(np.float32),
                        logp=np.concatenate([e["logp"] for e in eps]).astype(np.float64),
                        step=np.concatenate([e["step"] for e in eps]).astype(np.int64),
                        split=np.array([e["split"] for e in eps]),
                        index=np.array([e["index"] for e in eps], dtype=np.int64))


def _episode(env, u, first_obs, act_fn, cols, code):
    """Steps one episode with act_fn(t, obs) -> (a, logp); appends rows; (len, end, ret, dx)."""
    obs, t, ret = first_obs, 0, 0.0
    x0 = float(u.data.qpos[0])
    while True:
        qpos, qvel = u.data.qpos.copy(), u.data.qvel.copy()
        a, logp = act_fn(t, obs)
        a = np.asarray(a, dtype=np.float32)
        nobs, r, term, trunc, _ = env.step(a)
        term, trunc = bool(term), bool(trunc)
        for k, v in (("observations", obs), ("actions", a), ("rewards", r),
                     ("terminals", term), ("timeouts", trunc and not term),
                     ("next_observations", nobs), ("qpos", qpos), ("qvel", qvel),
                     ("logp", logp), ("level", code)):
            cols[k].append(v)
        ret += float(r)
        obs = nobs
        t += 1
        if term or trunc:
            return t, ("terminal" if term else "timeout"), ret, float(u.data.qpos[0]) - x0


def simulate_levels(env_key, env_cfg, seed, steps, levels, split, replay=None,
                    policy_dir=POLICY_DIR, log=print):
    """Rows of whole episodes, about steps/len(levels) per level; (arrays, episodes, info, env)."""
    import gymnasium as gym

    env = gym.make(env_cfg["env_id"], max_episode_steps=1000, **env_cfg["kwargs"])
    u = env.unwrapped
    master = np.random.default_rng(np.random.SeedSequence([seed, 10]))
    quota = -(-steps // len(levels))
    cols = {k: [] for k in ("observations", "actions", "rewards", "terminals", "timeouts",
                            "next_observations", "qpos", "qvel", "logp", "level")}
    episodes, info, total = [], {}, 0
    for level in levels:
        code = LEVEL_CODES[level]
        got, rets, dxs, n_ep = 0, [], [], 0
        if level == "medium-replay":
            assert replay is not None, "medium-replay needs --replay"
            if "split" in replay[0]:  # the committed subsample says which split
                pool = [i for i in range(len(replay)) if replay[i]["split"] == split]
            else:
                pool = [i for i in range(len(replay))
                        if (i % REPLAY_TEST_EVERY == REPLAY_TEST_EVERY - 1) == (split == "test")]
            order = master.permutation(pool)
            src = "replay"
        else:
            pol = load_policy(policy_file(env_key, level, policy_dir))
            src = os.path.relpath(pol.path, os.path.join(HERE, "..", ".."))
        while got < quota:
            start = total
            if level == "medium-replay":
                if n_ep >= len(order):
                    log(f"[{env_key}] medium-replay pool exhausted at {got} rows")
                    break
                idx = int(order[n_ep])
                ep = replay[idx]
                env.reset(seed=0)
                u.set_state(ep["qpos0"], ep["qvel0"])  # as reset_model does after its noise
                obs = u._get_obs()
                acts, lps = ep["actions"], ep["logp"]
                L, end, ret, dx = _episode(env, u, obs, lambda t, o: (acts[t], float(lps[t])),
                                           cols, code)
                assert L == len(acts), f"replay episode {idx}: ended after {L} of {len(acts)} rows"
                if "qpos" in ep:  # the re-simulation must reproduce the recording
                    err = max(np.abs(np.asarray(cols["qpos"][start:]) - ep["qpos"]).max(),
                              np.abs(np.asarray(cols["qvel"][start:]) - ep["qvel"]).max())
                    assert err <= 1e-9, f"replay episode {idx} re-simulated differs by {err}"
                meta = {"replay_episode": int(ep.get("index", idx)),
                        "train_steps": [int(ep["step"][0]),
                                                               int(ep["step"][-1])]}
            else:
                reset_seed = int(master.integers(0, 2 ** 31 - 1))
                rng = np.random.default_rng(np.random.SeedSequence([seed, 11, code, n_ep]))
                obs, _ = env.reset(seed=reset_seed)
                L, end, ret, dx = _episode(env, u, obs, lambda t, o: pol.act(o, rng), cols, code)
                meta = {"reset_seed": reset_seed}
            episodes.append({"episode": len(episodes), "start": start, "length": L, "end": end,
                             "level": level, "policy": src, "return": round(ret, 3),
                             "rootx_gain": round(dx, 4), **meta})
            got += L
            total += L
            rets.append(ret)
            dxs.append(dx)
            n_ep += 1
        info[level] = {"policy": src, "episodes": n_ep, "rows": got,
                       "return_mean": round(float(np.mean(rets)), 1),
                       "return_std": round(float(np.std(rets)), 1),
                       "normalised": round(normalised(env_key, float(np.mean(rets))), 1),
                       "rootx_gain_mean": round(float(np.mean(dxs)), 3),
                       "rootx_gain_max": round(float(np.max(dxs)), 3)}
        log(f"[{env_key}] {level}: {json.dumps(info[level])}")
    return dl.d4rl_arrays(cols, "infos/level", "level"), episodes, info, env
