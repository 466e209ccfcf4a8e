"""d3rlpy's SAC with quantile-regression critics on rlsysid's forward-model MDP: the paper's
stack, as the reference for rlsysid's own SAC (by hand, never in CI).

Three parts, each usable alone:

* **The forward-model MDP M_F** (docs/method.md §2, shared/src/engine/mdp.rs), ported to numpy and
  wrapped as a Gymnasium env: the observation is a window of w feature rows (scaled qpos
  without rootx, scaled qvel, scaled dataset action; oldest first), the action u in
  [-1, 1]^nq is mapped onto the Δqpos range, the state integrates
  q̂pos += Δqpos, q̂vel = Δqpos / dt (eq. (12)-(13)), every h predictions the rollout ends
  (reward 1 - Z_E over the rollout, the window and state reset to the truth), the reward
  at ordinary steps is -||s - ŝ||_2 over the scaled positions (eq. (14)); a reset picks a
  uniformly random episode and a start in [0, min(max_start, T - 2)]. The scalers and the
  Δ range are fitted as ModelMeta::fit does (shared/src/model/forward.rs, features.rs, scaler.rs),
  in float32 where the core is float32, the metrics in float64 (shared/src/engine/metrics.rs).
* **The check of the port** against the Rust engine (`check` command): a model file rolled
  out deterministically in this env (reset to row 0, horizon h: the same segments as the
  rollout engine) gives per-episode RMSEs and rollout-end rewards 1 - Z_E that must match
  `rlsysid eval --out DIR` of the same file (eval.json's per_episode), and the scalers and
  Δ range fitted here must match those of a model trained on the same file.
* **Training d3rlpy 2.8.1's SAC** (`train` command) with QR critics in rlsysid's loop
  (Algorithms 1-2: one whole dataset episode collected with the stochastic policy, then 10
  updates on uniform batches from a FIFO buffer), and writing its actor as an rlsysid model
  file that `rlsysid eval` reads: d3rlpy's NormalPolicy is exactly rlsysid's actor (trunk,
  μ head, log σ head clamped to [-20, 2], prediction tanh(μ)), and the trunk is built with
  Mish through a custom encoder factory (d3rlpy's VectorEncoderFactory has no Mish).

Run: see lab/pytorch/README.md (section "d3rlpy's SAC").
"""

import argparse
import json
import math
import os
import platform
import resource
import sys
import time
from dataclasses import dataclass

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the file reader, the env table, the scaler, the metric)
from d4rl_like import Dataset, Episode, MinMaxScaler, kl_series, pearson_distance, z_e  # noqa: E402

F32 = np.float32


# ----------------------------------------------------------------------------- data, Δ range, model metadata
# (the episodes, the scalers and the metrics: lab/d4rl_like.py)

def load_d4rl(path, min_len):
    """Episodes of a D4RL v2 file as trainer/src/data/d4rl.rs cuts them (d4rl_like.read_episodes);
    the env must be known (its position names go into the model file)."""
    data = dl.read_episodes(path, min_len)
    if data.env not in dl.ENVS:
        sys.exit(f"{path}: cannot tell the env")
    return data


def fit_delta(episodes, margin=0.05):
    """DeltaRange::fit for position-delta dynamics: the range of qpos[t+1] - qpos[t] (float32)
    over all transitions, widened by `margin` x its span (at least 1e-6) on each side."""
    d = np.concatenate([ep.qpos[1:] - ep.qpos[:-1] for ep in episodes]).astype(F32)
    lo, hi = d.min(0).astype(F32), d.max(0).astype(F32)
    m = F32(margin)
    span = np.maximum(hi - lo, F32(1e-6)).astype(F32)
    lo = (lo - m * span).astype(F32)
    hi = (hi + m * span).astype(F32)
    for j in range(len(lo)):
        if hi[j] <= lo[j]:
            lo[j] -= F32(0.5e-6)
            hi[j] += F32(0.5e-6)
            if hi[j] <= lo[j]:
                hi[j] = np.nextafter(hi[j], F32(np.inf))
    return lo, hi, m


@dataclass
class Meta:
    """What the MDP needs of a model (the fields of a model file's metadata, §5.1)."""
    env: str
    dt: float
    window: int
    nq: int
    nv: int
    na: int
    qpos_scaler: MinMaxScaler
    qvel_scaler: MinMaxScaler
    act_scaler: MinMaxScaler
    delta_lo: np.ndarray
    delta_hi: np.ndarray
    margin: float
    include_rootx: bool = False

    @property
    def row_dim(self):
        return self.nq - (0 if self.include_rootx else 1) + self.nv + self.na

    @property
    def obs_dim(self):
        return self.window * self.row_dim

    @classmethod
    def fit(cls, data, window, margin=0.05):
        """ModelMeta::fit: scalers on every row of the training episodes, the Δ range on all
        their transitions."""
        eps = data.episodes
        return cls(
            env=data.env, dt=data.dt, window=window,
            nq=eps[0].qpos.shape[1], nv=eps[0].qvel.shape[1], na=eps[0].act.shape[1],
            qpos_scaler=MinMaxScaler.fit(np.concatenate([e.qpos for e in eps])),
            qvel_scaler=MinMaxScaler.fit(np.concatenate([e.qvel for e in eps])),
            act_scaler=MinMaxScaler.fit(np.concatenate([e.act for e in eps])),
            **dict(zip(("delta_lo", "delta_hi", "margin"), fit_delta(eps, margin))),
        )

    @classmethod
    def from_json(cls, m):
        if m.get("dynamics", "position_delta") != "position_delta" or m.get("state_clamp") is not None or m.get("hedge"):
            sys.exit("only position-delta models without state box or hedge are ported")
        s, lay = m["scalers"], m["layout"]
        sc = lambda k: MinMaxScaler(s[k]["min"], s[k]["max"])
        env = m["env"].lower()
        return cls(env=env, dt=float(m["dt"]), window=int(m["window"]), nq=lay["nq"], nv=lay["nv"], na=lay["na"],
                   qpos_scaler=sc("qpos"), qvel_scaler=sc("qvel"), act_scaler=sc("action"),
                   delta_lo=np.asarray(m["delta"]["lo"], F32), delta_hi=np.asarray(m["delta"]["hi"], F32),
                   margin=F32(m["delta"]["margin"]), include_rootx=bool(lay["include_rootx"]))

    def to_json(self, hidden, algorithm, training):
        """The model file's metadata (shared/src/model/forward.rs ModelMeta)."""
        qn = list(dl.ENVS[self.env].qpos_names)
        vn = [f"{n}_vel" for n in qn]
        an = [f"a{i}" for i in range(self.na)]
        skip = 0 if self.include_rootx else 1
        return {
            "format_version": 1, "kind": "model", "env": dl.ENVS[self.env].name, "algorithm": algorithm,
            "network": {"input_dim": self.obs_dim, "hidden": list(hidden), "output_dim": self.nq, "activation": "mish",
                        "log_std_min": -20.0, "log_std_max": 2.0},
            "window": self.window, "dt": self.dt,
            "layout": {"include_rootx": self.include_rootx, "nq": self.nq, "nv": self.nv, "na": self.na},
            "target_names": qn, "qvel_names": vn, "action_names": an, "input_names": qn[skip:] + vn + an,
            "scalers": {"qpos": self.qpos_scaler.to_json(), "qvel": self.qvel_scaler.to_json(),
                        "action": self.act_scaler.to_json()},
            "delta": {"lo": [float(v) for v in self.delta_lo], "hi": [float(v) for v in self.delta_hi],
                      "margin": float(self.margin)},
            "dynamics": "position_delta",
            "training": training,
        }

    def row(self, qpos, qvel, act):
        """RowLayout::write: scaled qpos (without rootx), scaled qvel, scaled action."""
        skip = 0 if self.include_rootx else 1
        return np.concatenate([self.qpos_scaler.scale(qpos)[skip:], self.qvel_scaler.scale(qvel),
                               self.act_scaler.scale(act)]).astype(F32)

    def to_delta(self, u):
        """DeltaRange::to_delta: lo + 0.5 (u + 1) (hi - lo), in float32 and in that order."""
        return (self.delta_lo + (F32(0.5) * (u + F32(1.0))) * (self.delta_hi - self.delta_lo)).astype(F32)


# ----------------------------------------------------------------------------- the MDP (shared/src/engine/mdp.rs)

class ForwardMDP:
    """ForwardEnv of shared/src/engine/mdp.rs with the dense reward. `rng` is a numpy Generator
    (the Rust env's own generator is not reproduced: the episode and start choices are
    uniform in the same ranges)."""

    def __init__(self, meta, episodes, horizon=50, max_start=30, seed=0):
        if horizon < 1:
            raise ValueError("the rollout length h must be at least 1")
        self.meta, self.episodes, self.h, self.max_start = meta, episodes, horizon, max_start
        self.rng = np.random.default_rng(seed)
        self._cur = None

    def true_window(self, ep, t):
        """The window of true rows ending at row t, the first row repeated where history is short."""
        m = self.meta
        first = max(t - (m.window - 1), 0)
        rows = [m.row(ep.qpos[k], ep.qvel[k], ep.act[k]) for k in range(first, t + 1)]
        return [rows[0]] * (m.window - len(rows)) + rows

    def reset(self):
        ep = int(self.rng.integers(len(self.episodes)))
        last = len(self.episodes[ep].qpos) - 2
        start = int(self.rng.integers(0, min(self.max_start, last) + 1))
        return self.reset_to(ep, start)

    def reset_to(self, ep_index, start):
        e = self.episodes[ep_index]
        if start + 1 >= len(e.qpos):
            raise ValueError(f"start {start} leaves no step in an episode of {len(e.qpos)} rows")
        ts = self.meta.qpos_scaler.scale(e.qpos[start])
        self._cur = dict(ep=ep_index, t=start, since=0, qpos=e.qpos[start].copy(), qvel=e.qvel[start].copy(),
                         window=self.true_window(e, start), roll_true=[ts], roll_pred=[ts])
        return self.observation()

    def observation(self):
        return np.concatenate(self._cur["window"]).astype(F32)

    def position(self):
        return self._cur["ep"], self._cur["t"]

    def step(self, u):
        """Applies u (clamped to [-1, 1]); returns (obs, reward, done, info) with info's
        rollout_end, t (the row predicted) and qpos (the prediction, unscaled)."""
        m, c = self.meta, self._cur
        e = self.episodes[c["ep"]]
        u = np.clip(np.asarray(u, F32), F32(-1.0), F32(1.0))
        delta = m.to_delta(u)
        qpos = (c["qpos"] + delta).astype(F32)
        qvel = (delta.astype(np.float64) / m.dt).astype(F32)
        t = c["t"] + 1
        ps, ts = m.qpos_scaler.scale(qpos), m.qpos_scaler.scale(e.qpos[t])
        c["roll_pred"].append(ps)
        c["roll_true"].append(ts)
        c["since"] += 1
        done = t + 1 >= len(e.qpos)
        rollout_end = done or c["since"] >= self.h
        if rollout_end:
            reward = F32(1.0 - z_e(np.array(c["roll_true"]), np.array(c["roll_pred"])))
        else:
            s = F32(0.0)
            for a, b in zip(ps, ts):  # the f32 sum in order, as the core
                s = F32(s + (a - b) * (a - b))
            reward = -np.sqrt(s)
        c["t"] = t
        if rollout_end and not done:
            c.update(window=self.true_window(e, t), qpos=e.qpos[t].copy(), qvel=e.qvel[t].copy(), since=0,
                     roll_true=[ts], roll_pred=[ts])
        else:
            c["window"] = c["window"][1:] + [m.row(qpos, qvel, e.act[t])]
            c["qpos"], c["qvel"] = qpos, qvel
        return self.observation(), float(reward), done, {"rollout_end": rollout_end, "t": t, "qpos": qpos}


def make_gym_env(meta, episodes, horizon=50, max_start=30, seed=0):
    """ForwardMDP as a gymnasium.Env: reset(seed, options={"episode": i, "start": t}), step
    returning (obs, reward, terminated = the dataset episode ended, truncated = False, info)."""
    import gymnasium as gym

    class ForwardModelEnv(gym.Env):
        metadata = {"render_modes": []}

        def __init__(self):
            self.mdp = ForwardMDP(meta, episodes, horizon, max_start, seed)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (meta.obs_dim,), F32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, (meta.nq,), F32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            if seed is not None:
                self.mdp.rng = np.random.default_rng(seed)
            if options and "episode" in options:
                obs = self.mdp.reset_to(options["episode"], options.get("start", 0))
            else:
                obs = self.mdp.reset()
            ep, t = self.mdp.position()
            return obs, {"episode": ep, "t": t}

        def step(self, action):
            obs, r, done, info = self.mdp.step(action)
            return obs, r, done, False, info

    return ForwardModelEnv()


# ----------------------------------------------------------------------------- model files and deterministic rollouts

def mish(x):
    """shared/src/nn/mish.rs: x n/(n + 2), n = e^x (e^x + 2); x above 20."""
    e = np.exp(np.minimum(x, 20.0))
    n = e * (e + 2.0)
    return np.where(x > 20.0, x, x * n / (n + 2.0))


class NumpyActor:
    """The deterministic path of a model file's actor: trunk (Mish), μ head, tanh."""

    def __init__(self, tensors, hidden, dtype=np.float64):
        self.layers = [(tensors[f"actor.trunk.{i}.weight"].astype(dtype), tensors[f"actor.trunk.{i}.bias"].astype(dtype))
                       for i in range(len(hidden))]
        self.mu = (tensors["actor.mu.weight"].astype(dtype), tensors["actor.mu.bias"].astype(dtype))
        self.dtype = dtype

    def __call__(self, x):
        h = np.asarray(x, self.dtype)
        for w, b in self.layers:
            h = mish(h @ w.T + b)
        return np.tanh(h @ self.mu[0].T + self.mu[1]).astype(F32)


def read_model(path):
    from safetensors.numpy import load_file

    with open(path, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        raw = json.loads(f.read(n))["__metadata__"]["rlsysid"]
    meta_json = json.loads(raw)
    return meta_json, load_file(path)


def write_model(path, meta_json, tensors):
    """An rlsysid model file: the actor's tensors (f32, PyTorch layout) and the metadata
    under __metadata__["rlsysid"] (shared/src/model/forward.rs)."""
    from safetensors.numpy import save_file

    save_file({k: np.ascontiguousarray(v, F32) for k, v in tensors.items()}, path,
              metadata={"rlsysid": json.dumps(meta_json)})


def rollout_in_env(meta, policy, ep, h):
    """The deterministic rollout of one episode at horizon h through the MDP: reset to row 0,
    every step the policy's output; the rollout ends reset to the truth every h steps, so the
    segments are the rollout engine's (shared/src/engine/rollout.rs). Returns the predicted qpos
    (T x nq, row 0 the truth), the rewards of every step and which were rollout ends."""
    env = ForwardMDP(meta, [ep], horizon=h, max_start=0)
    obs = env.reset_to(0, 0)
    pred = ep.qpos.copy()
    rewards, ends = [], []
    while True:
        obs, r, done, info = env.step(policy(obs[None])[0])
        pred[info["t"]] = info["qpos"]
        rewards.append(r)
        ends.append(info["rollout_end"])
        if done:
            return pred, np.array(rewards), np.array(ends)


def score(meta, policy, episodes, horizons):
    """Per horizon: the mean over episodes of the episode RMSE (scaled qpos, rows 1..T-1,
    all nq positions), and per episode its RMSE and mean rollout-end reward 1 - Z_E."""
    out = {}
    for h in horizons:
        per = []
        for ep in episodes:
            pred, r, ends = rollout_in_env(meta, policy, ep, h)
            e = dl.episode_rmse(ep.qpos, pred, meta.qpos_scaler)
            per.append({"episode": ep.name, "rmse": e, "mean_rollout_reward": float(r[ends].mean()),
                        "reward_mean": float(r.mean())})
        out[h] = {"rmse_mean": float(np.mean([p["rmse"] for p in per])), "per_episode": per}
    return out


def hold_policy(meta):
    """u that the Δ range maps to Δ = 0 (hold_model.py), as a policy."""
    lo, hi = meta.delta_lo.astype(np.float64), meta.delta_hi.astype(np.float64)
    u0 = np.tanh(np.arctanh(2.0 * (0.0 - lo) / (hi - lo) - 1.0).astype(F32)).astype(F32)
    return lambda x: np.tile(u0, (len(x), 1))


# ----------------------------------------------------------------------------- self-test (numpy only)

def self_test():
    """Known answers: Z_E's factors by hand (the Rust unit tests' numbers), the window order,
    the Δ map, the reward of a perfect policy, the integration of a constant Δ."""
    y = np.array([[0.0], [1.0], [3.0], [6.0]])
    assert abs(pearson_distance(np.diff(y[:, 0]), np.diff(np.array([0.0, 1.0, 4.0, 6.0]))) - 0.5) < 1e-12
    assert abs(kl_series(np.array([0.0, 0, 0, 1]), np.array([0.0, 1, 1, 1]), 2, 0.5) - 0.4 * math.log(7 / 3)) < 1e-12
    assert abs(kl_series(np.array([0.0, 0, 0, 1]), np.array([0.0, 1, 1, 1]), 2, 0.0) - 0.5 * math.log(3)) < 1e-12
    assert abs(z_e(y, np.array([[0.0], [1.0], [4.0], [6.0]]), 2, 0.0) - 3.0) < 1e-12
    assert abs(z_e(y, y) - 1.0) < 1e-9
    assert pearson_distance(np.array([1.0, 1, 1]), np.array([2.0, 2, 2])) == 0.0
    assert pearson_distance(np.array([1.0, 1, 1]), np.array([2.0, 3, 2])) == 1.0
    # a synthetic system: nq = nv = 2, na = 1, T = 40
    rng = np.random.default_rng(0)
    T, dt = 40, 0.01
    q = np.cumsum(rng.normal(0, 0.01, (T, 2)), 0).astype(F32)
    v = rng.normal(0, 1, (T, 2)).astype(F32)
    a = rng.uniform(-1, 1, (T, 1)).astype(F32)
    data = Dataset("synthetic", "hopper", dt, [Episode("e", q, v, a)])
    meta = Meta.fit(data, window=3)
    assert meta.row_dim == 1 + 2 + 1 and meta.obs_dim == 12
    d = np.diff(q, axis=0)
    span = d.max(0) - d.min(0)
    assert np.allclose(meta.delta_lo, d.min(0) - 0.05 * span, atol=1e-7)
    assert np.allclose(meta.to_delta(np.array([-1, -1], F32)), meta.delta_lo, atol=1e-8)
    assert np.allclose(meta.to_delta(np.array([1, 1], F32)), meta.delta_hi, atol=1e-8)
    env = ForwardMDP(meta, data.episodes, horizon=7, max_start=0)
    obs = env.reset_to(0, 1)
    w = obs.reshape(3, -1)  # rows 0, 0, 1 (first row repeated)
    assert np.array_equal(w[0], w[1]) and np.array_equal(w[2], meta.row(q[1], v[1], a[1]))
    # the perfect policy (the true Δ, mapped back) has reward ~0 at ordinary steps, 1 - Z_E ~ 0 at ends
    lo, hi = meta.delta_lo.astype(np.float64), meta.delta_hi.astype(np.float64)
    total, n_end = 0.0, 0
    while True:
        _, t = env.position()
        u = (2.0 * (d[t] - lo) / (hi - lo) - 1.0).astype(F32)
        obs, r, done, info = env.step(u)
        assert abs(r) < 1e-4, r
        n_end += info["rollout_end"]
        if done:
            break
    assert n_end == math.ceil((T - 2) / 7), n_end
    # a constant Δ: q̂ = q_t0 + k Δ between resets, q̂vel = Δ / dt in the window
    u = np.array([0.3, -0.2], F32)
    pred, r, ends = rollout_in_env(meta, lambda x: np.tile(u, (len(x), 1)), data.episodes[0], 5)
    dl = meta.to_delta(u)
    for t in range(1, T):
        t0 = ((t - 1) // 5) * 5
        assert np.allclose(pred[t], q[t0] + (t - t0) * dl, atol=1e-5), t
    env = ForwardMDP(meta, data.episodes, horizon=50, max_start=0)
    env.reset_to(0, 0)
    obs, *_ = env.step(u)
    assert np.allclose(obs.reshape(3, -1)[-1][meta.nq - 1:meta.nq - 1 + meta.nv], meta.qvel_scaler.scale(dl / dt), atol=1e-5)
    print("self-test passed: Z_E factors by hand, window order, Δ map, perfect policy reward 0, constant-Δ integration")


# ----------------------------------------------------------------------------- the check against rlsysid eval

def check(args):
    """Rolls model files out in the Python MDP and compares with `rlsysid eval` of the same
    files (its eval.json, per episode), and ModelMeta::fit's port with a trained model's
    scalers and Δ range."""
    report = {"models": {}}
    worst = 0.0
    for path in args.model:
        mj, tensors = read_model(path)
        meta = Meta.from_json(mj)
        actor = NumpyActor(tensors, mj["network"]["hidden"], np.float32 if args.f32 else np.float64)
        test = load_d4rl(args.data, args.min_len)
        t0 = time.time()
        res = score(meta, actor, test.episodes, args.horizons)
        rep = {"wall_s": round(time.time() - t0, 1), "horizons": {}}
        if args.eval_json:
            with open(args.eval_json) as f:
                ev = json.load(f)
            label = args.label or os.path.splitext(os.path.basename(path))[0]
            for h in args.horizons:
                entry = next((e for e in ev["entries"] if e["model"] == label and e["horizon"] == h), None)
                if entry is None:
                    print(f"{path}: no entry for {label} h={h} in {args.eval_json}")
                    continue
                py = res[h]["per_episode"]
                rs = entry["per_episode"]
                assert len(py) == len(rs), f"{len(py)} episodes here, {len(rs)} in eval.json"
                d_rmse = max(abs(p["rmse"] - r["rmse"]) for p, r in zip(py, rs))
                d_rew = max(abs(p["mean_rollout_reward"] - r["mean_rollout_reward"]) for p, r in zip(py, rs))
                rel_rew = max(abs(p["mean_rollout_reward"] - r["mean_rollout_reward"]) / max(1.0, abs(r["mean_rollout_reward"]))
                              for p, r in zip(py, rs))
                worst = max(worst, d_rmse)
                rep["horizons"][h] = {"python_rmse_mean": res[h]["rmse_mean"], "rust_rmse_mean": entry["rmse"]["mean"],
                                      "max_abs_diff_episode_rmse": d_rmse, "max_abs_diff_rollout_reward": d_rew,
                                      "max_rel_diff_rollout_reward": rel_rew, "episodes": len(py)}
                print(f"{os.path.basename(path)} h={h}: RMSE python {res[h]['rmse_mean']:.6f} rust {entry['rmse']['mean']:.6f}; "
                      f"max |Δ| per episode: RMSE {d_rmse:.2e}, 1-Z_E {d_rew:.2e} (rel {rel_rew:.2e})")
        else:
            for h in args.horizons:
                print(f"{os.path.basename(path)} h={h}: RMSE python {res[h]['rmse_mean']:.6f}")
                rep["horizons"][h] = {"python_rmse_mean": res[h]["rmse_mean"]}
        report["models"][path] = rep
    if args.fit_data:
        mj, _ = read_model(args.model[0])
        ref = Meta.from_json(mj)
        mine = Meta.fit(load_d4rl(args.fit_data, args.fit_min_len), ref.window)
        diffs = {
            "qpos_min": float(np.abs(mine.qpos_scaler.min - ref.qpos_scaler.min).max()),
            "qpos_max": float(np.abs(mine.qpos_scaler.max - ref.qpos_scaler.max).max()),
            "qvel_min": float(np.abs(mine.qvel_scaler.min - ref.qvel_scaler.min).max()),
            "qvel_max": float(np.abs(mine.qvel_scaler.max - ref.qvel_scaler.max).max()),
            "action_min": float(np.abs(mine.act_scaler.min - ref.act_scaler.min).max()),
            "action_max": float(np.abs(mine.act_scaler.max - ref.act_scaler.max).max()),
            "delta_lo": float(np.abs(mine.delta_lo - ref.delta_lo).max()),
            "delta_hi": float(np.abs(mine.delta_hi - ref.delta_hi).max()),
        }
        report["fit"] = {"data": args.fit_data, "min_len": args.fit_min_len, "max_abs_diff": diffs}
        print(f"ModelMeta::fit port on {args.fit_data} (>= {args.fit_min_len} rows) vs {args.model[0]}: max |Δ| " +
              ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
    report["worst_episode_rmse_diff"] = worst
    if args.out:
        with open(args.out, "w") as f:
            json.dump(report, f, indent=1)
    if args.eval_json and worst > args.tol:
        sys.exit(f"FAILED: an episode's RMSE differs by {worst:.2e} > {args.tol:g}")


# ----------------------------------------------------------------------------- d3rlpy's SAC in rlsysid's loop

def build_d3rlpy_sac(args, meta):
    """d3rlpy's SACConfig with QR critics; the actor's and critics' encoders are d3rlpy's own
    VectorEncoder / VectorEncoderWithAction (Linear + activation per hidden layer) built with
    torch's Mish, which VectorEncoderFactory's activation names do not offer."""
    import d3rlpy
    import torch.nn as nn
    from d3rlpy.models.encoders import VectorEncoderFactory, register_encoder_factory
    from d3rlpy.models.torch.encoders import VectorEncoder, VectorEncoderWithAction

    class MishVectorEncoderFactory(VectorEncoderFactory):
        def create(self, observation_shape):
            return VectorEncoder(observation_shape=observation_shape, hidden_units=self.hidden_units, activation=nn.Mish())

        def create_with_action(self, observation_shape, action_size, discrete_action=False):
            return VectorEncoderWithAction(observation_shape=observation_shape, action_size=action_size,
                                           hidden_units=self.hidden_units, discrete_action=discrete_action,
                                           activation=nn.Mish())

        @staticmethod
        def get_type():
            return "mish_vector"

    try:
        register_encoder_factory(MishVectorEncoderFactory)
    except AssertionError:
        pass  # registered by an earlier call in this process
    MishEncoderFactory = lambda hidden: MishVectorEncoderFactory(hidden_units=hidden)

    hidden = [args.hidden] * args.layers
    cfg = d3rlpy.algos.SACConfig(
        actor_learning_rate=args.lr, critic_learning_rate=args.lr, temp_learning_rate=args.lr,
        batch_size=args.batch, gamma=args.gamma, tau=args.tau, n_critics=2, initial_temperature=1.0,
        actor_encoder_factory=MishEncoderFactory(hidden), critic_encoder_factory=MishEncoderFactory(hidden),
        q_func_factory=d3rlpy.models.QRQFunctionFactory(n_quantiles=args.quantiles),
    )
    algo = cfg.create(device="cpu:0")
    algo.create_impl((meta.obs_dim,), meta.nq)
    return algo, cfg


def actor_tensors(algo):
    """d3rlpy's NormalPolicy as rlsysid actor tensors (trunk, mu, log_std)."""
    pol = algo.impl.policy
    lin = [m for m in pol._encoder.modules() if m.__class__.__name__ == "Linear"]
    t = {}
    for i, l in enumerate(lin):
        t[f"actor.trunk.{i}.weight"] = l.weight.detach().numpy().copy()
        t[f"actor.trunk.{i}.bias"] = l.bias.detach().numpy().copy()
    t["actor.mu.weight"] = pol._mu.weight.detach().numpy().copy()
    t["actor.mu.bias"] = pol._mu.bias.detach().numpy().copy()
    t["actor.log_std.weight"] = pol._logstd.weight.detach().numpy().copy()
    t["actor.log_std.bias"] = pol._logstd.bias.detach().numpy().copy()
    return t


class Fifo:
    """A FIFO replay buffer of whole transitions (s, a, r, s', done), sampled uniformly with
    replacement (rlsysid's replay.rs and d3rlpy's FIFOBuffer hold the same transitions)."""

    def __init__(self, cap, obs_dim, act_dim):
        self.cap, self.n, self.i = cap, 0, 0
        self.s = np.zeros((cap, obs_dim), F32)
        self.s2 = np.zeros((cap, obs_dim), F32)
        self.a = np.zeros((cap, act_dim), F32)
        self.r = np.zeros((cap, 1), F32)
        self.d = np.zeros((cap, 1), F32)

    def add(self, s, a, r, s2, d):
        k = self.i
        self.s[k], self.a[k], self.r[k], self.s2[k], self.d[k] = s, a, r, s2, d
        self.i = (k + 1) % self.cap
        self.n = min(self.n + 1, self.cap)

    def sample(self, b, rng):
        k = rng.integers(0, self.n, b)
        return self.s[k], self.a[k], self.r[k], self.s2[k], self.d[k]


def minibatch(s, a, r, s2, d):
    """d3rlpy's TransitionMiniBatch from arrays (the fields this d3rlpy version has)."""
    import dataclasses

    from d3rlpy.dataset import TransitionMiniBatch

    names = {f.name for f in dataclasses.fields(TransitionMiniBatch)}
    n = len(s)
    kw = dict(observations=s, actions=a, rewards=r, next_observations=s2, terminals=d,
              intervals=np.ones((n, 1), F32))
    if "next_actions" in names:
        kw["next_actions"] = np.zeros_like(a)
    if "returns_to_go" in names:
        kw["returns_to_go"] = np.zeros_like(r)
    if "embeddings" in names:
        kw["embeddings"] = None
    if "transitions" in names:
        kw["transitions"] = []
    return TransitionMiniBatch(**kw)


def train(args):
    import d3rlpy
    import torch
    from d3rlpy.models.torch import get_parameter

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    d3rlpy.seed(args.seed)
    rng = np.random.default_rng(args.seed)
    os.makedirs(args.out, exist_ok=True)
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    t_start = time.time()
    data = load_d4rl(args.data, args.min_len)
    meta = Meta.fit(data, args.window)
    gym_env = make_gym_env(meta, data.episodes, args.horizon, args.max_start, seed=args.seed + 2)
    algo, cfg = build_d3rlpy_sac(args, meta)
    buf = Fifo(args.buffer, meta.obs_dim, meta.nq)
    eval_eps = data.episodes[: args.eval_episodes]
    print(f"{args.data}: {len(data.episodes)} episodes >= {args.min_len} rows ({sum(len(e.qpos) for e in data.episodes)} rows); "
          f"obs {meta.obs_dim}, act {meta.nq}; d3rlpy {d3rlpy.__version__}, torch {torch.__version__}", flush=True)
    log = open(os.path.join(args.out, "metrics.jsonl"), "w")

    def evaluate():
        pol = algo.impl.policy

        def policy(x):
            with torch.no_grad():
                return torch.tanh(pol(torch.from_numpy(np.asarray(x, F32))).mu).numpy()

        res = score(meta, policy, eval_eps, [args.eval_horizon])[args.eval_horizon]
        return res["rmse_mean"], float(np.mean([p["mean_rollout_reward"] for p in res["per_episode"]]))

    untrained = evaluate()
    print(f"untrained: eval RMSE h={args.eval_horizon} {untrained[0]:.4f}, 1-Z_E {untrained[1]:.3f}", flush=True)
    steps_total, grad_steps = 0, 0
    for it in range(1, args.episodes + 1):
        tc = time.process_time()
        obs, _ = gym_env.reset()
        rs, ends, steps = [], [], 0
        while True:
            a = algo.sample_action(obs[None])[0]
            obs2, r, term, trunc, info = gym_env.step(a)
            buf.add(obs, a, r, obs2, float(term))
            rs.append(r)
            if info["rollout_end"]:
                ends.append(r)
            steps += 1
            if term:
                break
            obs = obs2
        collect_s = time.process_time() - tc
        tu = time.process_time()
        acc = {}
        for _ in range(args.updates):
            m = algo.update(minibatch(*buf.sample(args.batch, rng)))
            for k, v in m.items():
                acc[k] = acc.get(k, 0.0) + float(v) / args.updates
        grad_steps += args.updates
        steps_total += steps
        line = {"episode": it, "steps": steps, "reward_sum": float(np.sum(rs)), "reward_mean": float(np.mean(rs)),
                "rollout_end_reward": float(np.mean(ends)), "critic_loss": acc.get("critic_loss"),
                "actor_loss": acc.get("actor_loss"), "temp_loss": acc.get("temp_loss"),
                "alpha": float(get_parameter(algo.impl.modules.log_temp).exp().item()),
                "d3rlpy_metrics": acc, "collect_cpu_s": collect_s, "update_cpu_s": time.process_time() - tu,
                "env_steps": steps_total, "grad_steps": grad_steps}
        if it % args.eval_every == 0 or it == args.episodes:
            line["eval_rmse"], line["eval_rollout_reward"] = evaluate()
        log.write(json.dumps(line) + "\n")
        log.flush()
        if it % 25 == 0 or it == args.episodes:
            print(f"ep {it}: reward {line['reward_mean']:.3f} end {line['rollout_end_reward']:.2f} critic {line['critic_loss']:.3f} "
                  f"actor {line['actor_loss']:.3f} α {line['alpha']:.4f}"
                  + (f" eval RMSE {line['eval_rmse']:.4f}" if "eval_rmse" in line else "")
                  + f" cpu {time.process_time():.0f}s", flush=True)
    log.close()
    ru = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (ru.ru_utime - ru0.ru_utime) + (ru.ru_stime - ru0.ru_stime)
    training = {"trainer": "lab/pytorch/d3rlpy_sac.py", "d3rlpy": d3rlpy.__version__, "torch": torch.__version__,
                "config": {k: v for k, v in vars(args).items() if k != "func"}, "data": [args.data],
                "counters": {"episode": args.episodes, "grad_steps": grad_steps, "env_steps": steps_total},
                "cpu_s": cpu, "wall_s": time.time() - t_start, "untrained_eval": {"rmse": untrained[0]}}
    mj = meta.to_json([args.hidden] * args.layers, "sac", training)
    path = os.path.join(args.out, "model.safetensors")
    write_model(path, mj, actor_tensors(algo))
    # the file's deterministic path must be d3rlpy's own prediction
    x = np.stack([gym_env.mdp.reset() for _ in range(16)])
    want = algo.predict(x)
    got = NumpyActor(read_model(path)[1], [args.hidden] * args.layers, np.float32)(x)
    dev = float(np.abs(want - got).max())
    summary = {"cpu_s": cpu, "wall_s": time.time() - t_start, "maxrss_mb": ru.ru_maxrss / 1024, "env_steps": steps_total,
               "grad_steps": grad_steps, "model_file_vs_d3rlpy_predict_max_abs": dev, "untrained_eval_rmse": untrained[0],
               "d3rlpy": d3rlpy.__version__, "torch": torch.__version__, "python": platform.python_version()}
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(f"wrote {path}; d3rlpy predict vs model file: max |Δ| {dev:.1e}; process CPU {cpu:.1f} s, wall {summary['wall_s']:.1f} s")


# ----------------------------------------------------------------------------- comparison of two runs

def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def compare(args):
    """Markdown tables: rlsysid eval's RMSE and skill per h for every model and trivial
    predictor, and the training curves of the two runs (means over blocks of episodes)."""
    with open(args.eval_json) as f:
        ev = json.load(f)
    L = []
    hs = ev["horizons"]
    rows = {}
    for e in ev["entries"] + ev.get("trivial", []):
        rows.setdefault(e["model"], {})[e["horizon"]] = e
    L += ["| predictor | " + " | ".join(f"h = {h}" for h in hs) + " |", "|---|" + "---|" * len(hs)]
    for name, byh in rows.items():
        cells = []
        for h in hs:
            e = byh.get(h)
            if e is None:
                cells.append("")
                continue
            sk = e.get("skill")
            cells.append(f"{e['rmse']['mean']:.4f}" + (f" ({sk:+.3f})" if sk is not None else ""))
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    L.append("")
    L.append("RMSE: mean over episodes of the episode RMSE of the scaled positions; in brackets the skill "
             "1 − RMSE/RMSE_hold. 1 − Z_E (mean rollout-end reward):")
    L.append("")
    L += ["| predictor | " + " | ".join(f"h = {h}" for h in hs) + " |", "|---|" + "---|" * len(hs)]
    for name, byh in rows.items():
        L.append(f"| {name} | " + " | ".join(f"{byh[h]['rollout_reward']['mean']:.2f}" if h in byh else "" for h in hs) + " |")
    L.append("")
    runs = [(lab, read_jsonl(p)) for lab, p in zip(args.labels.split(","), args.metrics)]
    blk = args.block
    n = min(len(r) for _, r in runs)
    keys = [("reward_mean", "reward/step"), ("rollout_end_reward", "1 − Z_E at ends"), ("alpha", "α"),
            ("critic_loss", "critic loss"), ("actor_loss", "actor loss")]
    L += ["| episodes | " + " | ".join(f"{k[1]} {lab}" for k in keys for lab, _ in runs) + " |",
          "|---|" + "---|" * (len(keys) * len(runs))]
    for a in range(0, n, blk):
        cells = []
        for k, _ in keys:
            for _, r in runs:
                vals = [x[k] for x in r[a:a + blk] if x.get(k) is not None]
                cells.append(f"{np.mean(vals):.4g}" if vals else "")
        L.append(f"| {a + 1}–{min(a + blk, n)} | " + " | ".join(cells) + " |")
    L.append("")
    L += ["| episode | " + " | ".join(f"eval RMSE h=50 {lab}" for lab, _ in runs) + " |", "|---|" + "---|" * len(runs)]
    evals = {lab: {x.get("episode", i + 1): x["eval_rmse"] for i, x in enumerate(r) if "eval_rmse" in x} for lab, r in runs}
    for ep in sorted(set().union(*[set(v) for v in evals.values()])):
        L.append(f"| {ep} | " + " | ".join(f"{evals[lab][ep]:.4f}" if ep in evals[lab] else "" for lab, _ in runs) + " |")
    text = "\n".join(L) + "\n"
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)


# ----------------------------------------------------------------------------- main

def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    st = sub.add_parser("self-test", help="known answers of the port (numpy only, seconds)")
    st.set_defaults(func=lambda a: self_test())
    c = sub.add_parser("check", help="the port against rlsysid eval of the same model files")
    c.add_argument("--model", action="append", required=True)
    c.add_argument("--data", required=True, help="the episodes eval scored")
    c.add_argument("--min-len", type=int, default=100)
    c.add_argument("--horizons", type=lambda s: [int(x) for x in s.split(",")], default=[10, 50, 100, 200, 500])
    c.add_argument("--eval-json", help="rlsysid eval's eval.json of the same model, data, --min-len and horizons")
    c.add_argument("--label", help="the model's label in eval.json (default: the file's stem)")
    c.add_argument("--fit-data", help="also fit the scalers and Δ range on this training file and compare with --model's")
    c.add_argument("--fit-min-len", type=int, default=100)
    c.add_argument("--f32", action="store_true", help="run the actor in float32 (default float64)")
    c.add_argument("--tol", type=float, default=1e-4)
    c.add_argument("--out", help="write the comparison as JSON")
    c.set_defaults(func=check)
    t = sub.add_parser("train", help="d3rlpy's SAC (QR critics) in rlsysid's loop; writes an rlsysid model file")
    t.add_argument("--data", required=True)
    t.add_argument("--out", required=True)
    t.add_argument("--min-len", type=int, default=100)
    t.add_argument("--window", type=int, default=10)
    t.add_argument("--horizon", type=int, default=50)
    t.add_argument("--max-start", type=int, default=30)
    t.add_argument("--episodes", type=int, default=600)
    t.add_argument("--updates", type=int, default=10, help="gradient updates after each collected episode")
    t.add_argument("--hidden", type=int, default=128)
    t.add_argument("--layers", type=int, default=3)
    t.add_argument("--quantiles", type=int, default=32)
    t.add_argument("--batch", type=int, default=256)
    t.add_argument("--lr", type=float, default=3e-4)
    t.add_argument("--gamma", type=float, default=0.99)
    t.add_argument("--tau", type=float, default=0.005)
    t.add_argument("--buffer", type=int, default=200_000)
    t.add_argument("--eval-every", type=int, default=50)
    t.add_argument("--eval-episodes", type=int, default=8)
    t.add_argument("--eval-horizon", type=int, default=50)
    t.add_argument("--threads", type=int, default=1)
    t.add_argument("--seed", type=int, default=0)
    t.set_defaults(func=train)
    cp = sub.add_parser("compare", help="tables of an rlsysid eval.json and of two runs' metrics.jsonl")
    cp.add_argument("--eval-json", required=True)
    cp.add_argument("--metrics", action="append", required=True, help="metrics.jsonl of each run (repeatable)")
    cp.add_argument("--labels", required=True, help="comma-separated labels of the --metrics runs")
    cp.add_argument("--block", type=int, default=50, help="episodes per row of the curves table")
    cp.add_argument("--out", help="write the tables (Markdown) here")
    cp.set_defaults(func=compare)
    a = p.parse_args(argv)
    a.func(a)


if __name__ == "__main__":
    main()
