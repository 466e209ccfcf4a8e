#!/usr/bin/env python3
"""rlsysid dataset generator: simulated MuJoCo trajectories in the D4RL v2 HDF5 layout.

Simulates the Gymnasium v5 environments ``Hopper-v5``, ``Walker2d-v5`` and
``HalfCheetah-v5`` (real MuJoCo physics, default env parameters) under a mixture of
behaviour policies and writes one flat HDF5 file per (env, split) with exactly the
D4RL v2 keys (see docs/method.md §1):

    observations       (N, obs) f32   o_t (what env.step / env.reset returned)
    actions            (N, act) f32   a_t (the clipped action actually applied)
    rewards            (N,)     f32   r_t
    terminals          (N,)     bool  the episode ended by failure after a_t
    timeouts           (N,)     bool  the episode was cut by the time limit after a_t
    next_observations  (N, obs) f32   o_{t+1} (the real next obs, also at episode ends)
    infos/qpos         (N, nq)  f64   env.unwrapped.data.qpos BEFORE step t
    infos/qvel         (N, nv)  f64   env.unwrapped.data.qvel BEFORE step t
    infos/action_log_probs (N,) f64   log-density of the behaviour policy's action (below)

plus two optional extras that D4RL readers ignore:

    infos/episode_policy (N,) int8    behaviour-policy kind of the row's episode
                                      (0 uniform, 1 smooth, 2 pd_gait; see attr ``codes``)
    metadata/episode_policies  scalar bytes: JSON list, one entry per episode:
                                      start row, length, end kind, reset seed, policy
                                      kind and all of its sampled parameters

Root attributes record the generator name and version, the mujoco / gymnasium / h5py /
numpy versions, env id, env kwargs (JSON), seed, split, policy kinds with their mixture
weights and parameter ranges (JSON), dt (= env.unwrapped.dt), frame_skip,
terminate_when_unhealthy, max_episode_steps, env_name and a creation note. The
files carry no timestamps, so the same command gives byte-identical files.

Observations (checked for EVERY row, to 1e-5, before the file is written; the Rust
reader does the same check):
    Hopper / Walker2d : o_t = qpos[1:] ++ clip(qvel, -10, 10)
    HalfCheetah       : o_t = qpos[1:] ++ qvel
which is what Gymnasium v5 returns with its default
``exclude_current_positions_from_observation=True``.

Episodes
--------
Every episode ends with ``terminals`` or ``timeouts`` True at its last row (never
both: if the env reports both, the failure wins and ``timeouts`` stays False). The
time limit is ``max_episode_steps = 1000`` for every env (Gymnasium's default), so
``timeouts`` is True at row 1000 of an episode that survives. The generator
simulates whole episodes until at least ``--steps`` transitions are collected (the last
episode is kept whole, so N is slightly above ``--steps``).

terminate_when_unhealthy
------------------------
Kept ON (the Gymnasium / D4RL default) for Hopper and Walker2d. With it OFF the
simulator keeps running after a fall and, under random-like policies, 95-99 % of the
steps are spent lying on the floor: such data teaches a forward model mostly the
dynamics of a body at rest in contact with the ground, which is not what D4RL's
files (or the paper's test episodes) contain, and the fall itself would not be marked.
With it ON the data stays in the healthy region that D4RL covers and ``terminals``
keeps its D4RL meaning. Short episodes are the price; the ``pd_gait`` policy
(a PD controller with balance feedback, below) keeps the robots upright for hundreds
to 1000 steps while still moving every joint, so each training file has many
episodes of length >= 100 and several >= 500 (the trainer's minimum-length filters).
HalfCheetah has no health check and never terminates: all its episodes end by
timeout at 1000 steps.

Behaviour policies (one kind per episode: the first episodes use each kind once, in a
random order, later ones draw a kind with the env's mixture weights; all parameters are
sampled per episode and recorded in ``metadata/episode_policies``)
-----------------------------------------------------------------------------------
uniform  a_t ~ U(low, high) i.i.d. per step (the action box is [-1, 1]^act).
         log-prob: exact, -sum(log(high - low)) = -act*log 2.
smooth   a_t = clip(sum_k A_k sin(2 pi f_k t dt + phi_k) + x_t, -1, 1) per action dim,
         K = 3 sinusoids with random frequencies (Hz of simulated time), phases and
         amplitudes (an overall scale drawn per episode), plus an Ornstein-Uhlenbeck
         process x_t (x_{t+1} = x_t - theta x_t dt + sigma sqrt(dt) eps).
         log-prob: log-density of the UNCLIPPED action given the policy's internal
         state (a Gaussian of std sigma sqrt(dt) per dim, i.e. of the OU innovation).
pd_gait  a_t = clip(kp (q*_t - q_t) - kd qdot_t + balance_t + sigma eps_t, -1, 1) on the
         actuated joints, q*_t = c + A sin(2 pi f t dt + phi) + s P (1 - cos(2 pi f_s t dt))/2
         sinusoidal joint targets (one frequency, per-joint amplitudes / phases /
         offsets) plus, for Hopper / Walker2d, a slow coordinated "squat" of amplitude
         s along a fixed joint pattern P (hip/knee/ankle, found by a search for large
         joint motion that keeps the robot upright), and for Hopper /
         Walker2d a balance term on the foot (ankle) actuators,
         k_pitch * rooty + k_xvel * rootx_vel, which keeps the robot upright.
         log-prob: log-density of the UNCLIPPED action under N(mean, sigma^2 I).
Clipping is ignored in the log-probs of smooth and pd_gait (the clipped action has no
density at the bounds); 0 would be written for a policy without a density (none here).

D4RL-like levels (trained policies)
-----------------------------------
``--levels random,medium,expert,medium-replay`` replaces the scripted policies by the
trained behaviour policies of ``data/policies/`` (SB3 actors run in numpy by
policy_np.py; no PyTorch needed) and the medium run's replay, in equal parts; see
levels.py. The rows then carry ``infos/level`` instead of ``infos/episode_policy``.
``--all-levels`` regenerates the six bundled ``data/<env>-mixed-<split>-v2.hdf5``;
``--make-replay RUN`` writes the committed medium-replay subsample of a training run.

CLI
---
    python lab/datagen/generate.py --env hopper --split train --seed 101 \
        --steps 18000 --out data/hopper-train-v2.hdf5
    python lab/datagen/generate.py --all            # every bundled file, recorded seeds
    python lab/datagen/generate.py --all --list     # show the recorded commands
    python lab/datagen/generate.py --env hopper --levels random,medium,expert,medium-replay \
        --split train --seed 111 --steps 50000 --out data/hopper-mixed-train-v2.hdf5
    python lab/datagen/generate.py --all-levels     # every bundled mixed-level file
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import d4rl_like as dl  # noqa: E402  (the env table, the D4RL layout)

GENERATOR_NAME = "rlsysid-datagen"
GENERATOR_VERSION = "1.0.0"
MAX_EPISODE_STEPS = dl.MAX_EPISODE_STEPS
# The generator's path as the files record it (root attributes `generator_script` and
# `note`): where it lived when the committed files were made. Kept so that the same
# command still gives a byte-identical file; the script is lab/datagen/generate.py.
RECORDED_SCRIPT = "scripts/datagen/generate.py"

POLICY_CODES = {"uniform": 0, "smooth": 1, "pd_gait": 2}


def _env(key):
    """The system's id, name, kwargs and observation clipping (lab/d4rl_like.py)."""
    e = dl.ENVS[key]
    return {"env_id": e.gym_id, "env_name": e.name, "kwargs": dict(e.kwargs), "clip_qvel": e.clip_qvel}


# Per-env configuration. `feet` are the action indices of the ankle actuators that
# receive the balance feedback; `mix` are the policy mixture weights.
ENVS = {
    "hopper": {
        **_env("hopper"),
        "feet": [2],
        "squat_pattern": [-0.5, -1.0, 1.0],
        "mix": {"uniform": 0.15, "smooth": 0.20, "pd_gait": 0.65},
        "pd": {
            "kp": [2.0, 5.0], "kd": [0.1, 0.4], "amp": [0.0, 0.25], "offset": [-0.05, 0.05],
            "freq": [0.5, 3.0], "sigma": [0.05, 0.3],
            "k_pitch": [-1.0, 1.0], "k_xvel": [-1.0, 0.0],
            "squat_amp": [0.0, 0.4], "squat_freq": [0.3, 1.5],
        },
    },
    "walker2d": {
        **_env("walker2d"),
        "feet": [2, 5],
        "squat_pattern": [1.0, -2.0, 1.0, 1.0, -2.0, 1.0],
        "mix": {"uniform": 0.15, "smooth": 0.20, "pd_gait": 0.65},
        "pd": {
            "kp": [1.5, 4.0], "kd": [0.05, 0.25], "amp": [0.0, 0.25], "offset": [-0.05, 0.05],
            "freq": [0.5, 3.0], "sigma": [0.03, 0.2],
            "k_pitch": [-3.0, -1.5], "k_xvel": [-1.5, -0.7],
            "squat_amp": [0.0, 0.3], "squat_freq": [0.3, 1.5],
        },
    },
    "halfcheetah": {
        **_env("halfcheetah"),
        "feet": [],
        "squat_pattern": [],
        "mix": {"uniform": 0.3, "smooth": 0.35, "pd_gait": 0.35},
        "pd": {
            "kp": [1.0, 4.0], "kd": [0.05, 0.3], "amp": [0.1, 0.8], "offset": [-0.3, 0.3],
            "freq": [0.5, 4.0], "sigma": [0.05, 0.4],
            "k_pitch": [0.0, 0.0], "k_xvel": [0.0, 0.0],
            "squat_amp": [0.0, 0.0], "squat_freq": [0.0, 0.0],
        },
    },
}

SMOOTH = {"n_sin": 3, "freq": [0.2, 3.0], "scale": [0.2, 1.0],
          "ou_theta": [1.0, 5.0], "ou_std": [0.1, 0.5]}

# The bundled files under data/ and the seeds they were made with (train and test
# use different seeds). `--all` regenerates exactly these.
BUNDLED = [
    ("hopper", "train", 101, 18000),
    ("hopper", "test", 201, 4000),
    ("walker2d", "train", 102, 12000),
    ("walker2d", "test", 202, 3000),
    ("halfcheetah", "train", 103, 10000),
    ("halfcheetah", "test", 203, 3000),
]


def _u(rng, lo_hi, size=None):
    lo, hi = lo_hi
    return rng.uniform(lo, hi, size)


class UniformPolicy:
    kind = "uniform"

    def __init__(self, rng, low, high):
        self.rng, self.low, self.high = rng, low, high
        self.logp = -float(np.sum(np.log(high - low)))

    def params(self):
        return {"low": self.low.tolist(), "high": self.high.tolist()}

    def reset(self):
        pass

    def act(self, t, data):
        return self.rng.uniform(self.low, self.high), self.logp


class SmoothPolicy:
    kind = "smooth"

    def __init__(self, rng, act_dim, dt):
        self.rng, self.dt = rng, dt
        K = SMOOTH["n_sin"]
        scale = _u(rng, SMOOTH["scale"])
        w = rng.dirichlet(np.ones(K), size=act_dim)  # (act, K) amplitude split
        self.amp = scale * w
        self.freq = _u(rng, SMOOTH["freq"], (act_dim, K))
        self.phase = rng.uniform(0, 2 * np.pi, (act_dim, K))
        self.theta = _u(rng, SMOOTH["ou_theta"])
        ou_std = _u(rng, SMOOTH["ou_std"])
        self.sigma = ou_std * math.sqrt(2 * self.theta)  # stationary std = ou_std
        self.step_std = self.sigma * math.sqrt(dt)
        self.x = rng.normal(0, ou_std, act_dim)
        self._p = {"scale": scale, "amp": self.amp.tolist(), "freq_hz": self.freq.tolist(),
                   "phase": self.phase.tolist(), "ou_theta": self.theta,
                   "ou_stationary_std": ou_std, "ou_sigma": self.sigma}

    def params(self):
        return self._p

    def act(self, t, data):
        time_s = t * self.dt
        eps = self.rng.standard_normal(self.x.shape)
        if t > 0:  # OU step (the initial state was drawn from the stationary law)
            self.x = self.x - self.theta * self.x * self.dt + self.step_std * eps
            logp = float(np.sum(-0.5 * eps ** 2 - math.log(self.step_std)
                                - 0.5 * math.log(2 * math.pi)))
        else:
            std0 = self._p["ou_stationary_std"]
            logp = float(np.sum(-0.5 * (self.x / std0) ** 2 - math.log(std0)
                                - 0.5 * math.log(2 * math.pi)))
        a = np.sum(self.amp * np.sin(2 * np.pi * self.freq * time_s + self.phase), axis=1) + self.x
        return np.clip(a, -1.0, 1.0), logp


class PDGaitPolicy:
    kind = "pd_gait"

    def __init__(self, rng, act_dim, dt, cfg):
        self.rng, self.dt = rng, dt
        p = cfg["pd"]
        self.kp = _u(rng, p["kp"])
        self.kd = _u(rng, p["kd"])
        self.amp = _u(rng, p["amp"]) * rng.uniform(0.3, 1.0, act_dim)
        self.offset = _u(rng, p["offset"], act_dim)
        self.freq = _u(rng, p["freq"])
        self.phase = rng.uniform(0, 2 * np.pi, act_dim)
        self.sigma = _u(rng, p["sigma"])
        self.k_pitch = _u(rng, p["k_pitch"])
        self.k_xvel = _u(rng, p["k_xvel"])
        self.feet = list(cfg["feet"])
        self.squat_pattern = np.asarray(cfg["squat_pattern"] or np.zeros(act_dim), dtype=np.float64)
        self.squat_amp = _u(rng, p["squat_amp"])
        self.squat_freq = _u(rng, p["squat_freq"])
        self._p = {"kp": self.kp, "kd": self.kd, "amp": self.amp.tolist(),
                   "offset": self.offset.tolist(), "freq_hz": self.freq,
                   "phase": self.phase.tolist(), "sigma": self.sigma,
                   "k_pitch": self.k_pitch, "k_xvel": self.k_xvel, "feet": self.feet,
                   "squat_amp": self.squat_amp, "squat_freq_hz": self.squat_freq,
                   "squat_pattern": self.squat_pattern.tolist()}

    def params(self):
        return self._p

    def act(self, t, data):
        q = data.qpos[3:]
        qd = data.qvel[3:]
        time_s = t * self.dt
        target = (self.offset + self.amp * np.sin(2 * np.pi * self.freq * time_s + self.phase)
                  + self.squat_amp * self.squat_pattern
                  * 0.5 * (1.0 - np.cos(2 * np.pi * self.squat_freq * time_s)))
        mean = self.kp * (target - q) - self.kd * qd
        if self.feet:
            mean[self.feet] += self.k_pitch * data.qpos[2] + self.k_xvel * data.qvel[0]
        eps = self.rng.standard_normal(mean.shape)
        a = mean + self.sigma * eps
        logp = float(np.sum(-0.5 * eps ** 2 - math.log(self.sigma) - 0.5 * math.log(2 * math.pi)))
        return np.clip(a, -1.0, 1.0), logp


def make_policy(kind, rng, env, cfg):
    u = env.unwrapped
    low = env.action_space.low.astype(np.float64)
    high = env.action_space.high.astype(np.float64)
    if kind == "uniform":
        return UniformPolicy(rng, low, high)
    if kind == "smooth":
        return SmoothPolicy(rng, low.shape[0], u.dt)
    if kind == "pd_gait":
        return PDGaitPolicy(rng, low.shape[0], u.dt, cfg)
    raise ValueError(kind)


def rebuild_obs(qpos, qvel, clip_qvel):
    """The D4RL observation (docs/method.md §1.1) from simulator state (works on rows or batches)."""
    v = np.clip(qvel, -10.0, 10.0) if clip_qvel else qvel
    return np.concatenate([qpos[..., 1:], v], axis=-1)


def check_consistency(obs, qpos, qvel, clip_qvel, what="observations"):
    rebuilt = rebuild_obs(qpos, qvel, clip_qvel)
    err = np.abs(obs.astype(np.float64) - rebuilt)
    worst = float(err.max()) if err.size else 0.0
    if not worst <= 1e-5:
        row = int(np.unravel_index(np.argmax(err), err.shape)[0])
        raise AssertionError(f"{what}[{row}] differs from rebuilt qpos/qvel by {worst:g} > 1e-5")
    return worst


def simulate(env_key, seed, steps, max_episode_steps=MAX_EPISODE_STEPS, log=True):
    """Simulate whole episodes until >= steps transitions; returns (arrays, episodes, env)."""
    import gymnasium as gym
    import mujoco

    # MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the current
    # directory (e.g. the 'settotalmass' deprecation of the v5 XMLs); print to stderr.
    mujoco.set_mju_user_warning(lambda msg: print(f"mujoco warning: {msg}", file=sys.stderr))
    cfg = ENVS[env_key]
    env = gym.make(cfg["env_id"], max_episode_steps=max_episode_steps, **cfg["kwargs"])
    u = env.unwrapped
    master = np.random.default_rng(np.random.SeedSequence([seed, 0]))
    kinds = list(cfg["mix"].keys())
    weights = np.array([cfg["mix"][k] for k in kinds], dtype=np.float64)
    weights /= weights.sum()

    cols = {k: [] for k in ("observations", "actions", "rewards", "terminals", "timeouts",
                            "next_observations", "qpos", "qvel", "logp", "kind")}
    episodes = []
    total, ep = 0, 0
    t0 = time.time()
    # the first len(kinds) episodes use every kind once (random order), so that even a
    # small file covers all policies; later episodes draw a kind by the mixture weights
    first = [kinds[i] for i in master.permutation(len(kinds))]
    while total < steps:
        if ep < len(first):
            kind = first[ep]
        else:
            kind = kinds[int(master.choice(len(kinds), p=weights))]
        reset_seed = int(master.integers(0, 2 ** 31 - 1))
        prng = np.random.default_rng(np.random.SeedSequence([seed, 1, ep]))
        policy = make_policy(kind, prng, env, cfg)
        obs, _ = env.reset(seed=reset_seed)
        env.action_space.seed(reset_seed)
        start = total
        t = 0
        end = None
        while True:
            qpos = u.data.qpos.copy()
            qvel = u.data.qvel.copy()
            a, logp = policy.act(t, u.data)
            a = np.asarray(a, dtype=np.float32)
            nobs, r, term, trunc, _ = env.step(a)
            term, trunc = bool(term), bool(trunc)
            cols["observations"].append(obs)
            cols["actions"].append(a)
            cols["rewards"].append(r)
            cols["terminals"].append(term)
            cols["timeouts"].append(trunc and not term)
            cols["next_observations"].append(nobs)
            cols["qpos"].append(qpos)
            cols["qvel"].append(qvel)
            cols["logp"].append(logp)
            cols["kind"].append(POLICY_CODES[kind])
            obs = nobs
            t += 1
            total += 1
            if term or trunc:
                end = "terminal" if term else "timeout"
                break
        episodes.append({"episode": ep, "start": start, "length": t, "end": end,
                         "reset_seed": reset_seed, "policy": kind, "params": policy.params()})
        ep += 1
    if log:
        print(f"[{env_key}] simulated {total} steps, {ep} episodes in {time.time() - t0:.1f}s",
              file=sys.stderr)
    return dl.d4rl_arrays(cols, "infos/episode_policy", "kind"), episodes, env


def validate(arrays, env_key):
    """Every check the Rust reader does, plus layout sanity. Raises on failure."""
    cfg = ENVS[env_key]
    obs, nobs = arrays["observations"], arrays["next_observations"]
    qpos, qvel = arrays["infos/qpos"], arrays["infos/qvel"]
    check_consistency(obs, qpos, qvel, cfg["clip_qvel"])
    term, tout = arrays["terminals"], arrays["timeouts"]
    ends = term | tout
    assert ends[-1], "last row must end an episode"
    assert not np.any(term & tout), "terminal and timeout both set on a row"
    # within an episode, next_observations[t] == observations[t+1]
    inside = ~ends[:-1]
    assert np.array_equal(nobs[:-1][inside], obs[1:][inside]), "next_obs/obs mismatch inside episode"
    n = obs.shape[0]
    for k, v in arrays.items():
        assert v.shape[0] == n, k
    return np.diff(np.concatenate([[-1], np.flatnonzero(ends)]))


def library_versions():
    import gymnasium
    import h5py
    import mujoco
    return {"mujoco": mujoco.__version__, "gymnasium": gymnasium.__version__,
            "h5py": h5py.__version__, "numpy": np.__version__}


def write_h5(path, arrays, attrs, episodes, compression=True,
             codes_key="infos/episode_policy", codes=POLICY_CODES):
    import h5py

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    comp = dict(compression="gzip", compression_opts=4, shuffle=True) if compression else {}
    with h5py.File(tmp, "w") as f:
        for k, v in arrays.items():
            chunks = None
            if compression:
                rows = max(1, min(v.shape[0], max(1, (1 << 16) // max(1, v[:1].nbytes))))
                chunks = (rows,) + v.shape[1:]
            f.create_dataset(k, data=v, chunks=chunks, **comp)
        f[codes_key].attrs["codes"] = json.dumps(codes)
        f.create_dataset("metadata/episode_policies",
                         data=np.bytes_(json.dumps(episodes, separators=(",", ":"))))
        for k, v in attrs.items():
            f.attrs[k] = v
    os.replace(tmp, path)


def build_attrs(env_key, env, seed, split, steps, episodes, extra_note=""):
    cfg = ENVS[env_key]
    u = env.unwrapped
    vers = library_versions()
    kinds_used = sorted({e["policy"] for e in episodes})
    policy_desc = {
        "mixture_weights": cfg["mix"],
        "uniform": {"dist": "U(action_space.low, action_space.high) iid per step"},
        "smooth": {"form": "clip(sum_k amp*sin(2pi f t dt + phase) + OU, -1, 1)", **SMOOTH},
        "pd_gait": {"form": "clip(kp*(c + A sin(2pi f t dt + phi) + squat_amp*squat_pattern*"
                            "(1-cos(2pi squat_freq t dt))/2 - q) - kd*qdot "
                            "+ [feet] k_pitch*rooty + k_xvel*rootx_vel + sigma*N(0,1), -1, 1)",
                    "feet": cfg["feet"], "squat_pattern": cfg["squat_pattern"], **cfg["pd"]},
        "kinds_used": kinds_used,
        "per_episode": "metadata/episode_policies (JSON), infos/episode_policy (per row code)",
        "action_log_probs": "uniform: exact log-density; smooth, pd_gait: Gaussian log-density "
                            "of the unclipped action given the policy's internal state "
                            "(clipping ignored); 0 where no density is defined",
    }
    twu = bool(cfg["kwargs"].get("terminate_when_unhealthy", False))
    return {
        "generator": GENERATOR_NAME,
        "generator_version": GENERATOR_VERSION,
        "generator_script": RECORDED_SCRIPT,
        "mujoco_version": vers["mujoco"],
        "gymnasium_version": vers["gymnasium"],
        "h5py_version": vers["h5py"],
        "numpy_version": vers["numpy"],
        "env_id": cfg["env_id"],
        "env_name": cfg["env_name"],
        "env_kwargs": json.dumps({**cfg["kwargs"], "max_episode_steps": MAX_EPISODE_STEPS},
                                 sort_keys=True),
        "seed": int(seed),
        "split": split,
        "requested_steps": int(steps),
        "n_steps": int(sum(e["length"] for e in episodes)),
        "n_episodes": len(episodes),
        "policies": json.dumps(policy_desc, sort_keys=True),
        "dt": float(u.dt),
        "frame_skip": int(u.frame_skip),
        "terminate_when_unhealthy": twu,
        "max_episode_steps": MAX_EPISODE_STEPS,
        "observation_layout": ("qpos[1:] ++ clip(qvel,-10,10)" if cfg["clip_qvel"]
                               else "qpos[1:] ++ qvel"),
        "note": ("Simulated with the real MuJoCo simulator (Gymnasium v5 env, default "
                 "parameters) by the rlsysid generator; D4RL v2 layout; infos/qpos and "
                 "infos/qvel are the simulator state BEFORE step t. Regenerate with: "
                 f"python {RECORDED_SCRIPT} --env {env_key} --split {split} "
                 f"--seed {seed} --steps {steps}." + (" " + extra_note if extra_note else "")),
    }


def length_stats(lengths):
    lengths = np.asarray(lengths)
    return {"episodes": int(lengths.size), "steps": int(lengths.sum()),
            "len_min": int(lengths.min()), "len_median": float(np.median(lengths)),
            "len_max": int(lengths.max()), "ge100": int((lengths >= 100).sum()),
            "ge500": int((lengths >= 500).sum()), "eq1000": int((lengths >= 1000).sum())}


def generate_one(env_key, split, seed, steps, out):
    arrays, episodes, env = simulate(env_key, seed, steps)
    lengths = validate(arrays, env_key)
    attrs = build_attrs(env_key, env, seed, split, steps, episodes)
    write_h5(out, arrays, attrs, episodes)
    st = length_stats(lengths)
    by_kind = {}
    for e in episodes:
        by_kind.setdefault(e["policy"], []).append(e["length"])
    st["by_policy"] = {k: {"episodes": len(v), "median_len": float(np.median(v)),
                           "ge500": int(np.sum(np.array(v) >= 500))} for k, v in by_kind.items()}
    st.update({"file": out, "env": env_key, "split": split, "seed": seed,
               "dt": attrs["dt"], "bytes": os.path.getsize(out)})
    print(json.dumps(st))
    env.close()
    return st


# The bundled D4RL-like files (data/<env>-mixed-<split>-v2.hdf5): random + medium +
# expert + medium-replay in equal parts. `--all-levels` regenerates exactly these.
BUNDLED_LEVELS = [
    ("hopper", "train", 111, 50000),
    ("hopper", "test", 211, 10000),
    ("walker2d", "train", 112, 40000),
    ("walker2d", "test", 212, 8000),
    ("halfcheetah", "train", 113, 40000),
    ("halfcheetah", "test", 213, 8000),
]


def generate_levels(env_key, split, seed, steps, levels, out, replay_src=None, policy_dir=None):
    """One D4RL-like file from the trained policies (levels.py); prints its stats as JSON."""
    from levels import LEVEL_CODES, load_replay, policy_file, simulate_levels, POLICY_DIR
    from policy_np import read_safetensors

    policy_dir = policy_dir or POLICY_DIR
    replay = None
    if "medium-replay" in levels:
        src = replay_src or os.path.join(policy_dir, f"{env_key}-medium-replay.npz")
        replay = load_replay(src)
        if os.path.isdir(src):  # a training run: only what was collected until the medium step
            _, meta = read_safetensors(policy_file(env_key, "medium", policy_dir))
            until = int(meta["step"])
            replay = [e for e in replay if int(e["step"][-1]) < until]
        print(f"[{env_key}] medium-replay: {len(replay)} recorded episodes from {src}",
              file=sys.stderr)
    log = lambda m: print(m, file=sys.stderr)  # noqa: E731
    arrays, episodes, info, env = simulate_levels(env_key, ENVS[env_key], seed, steps, levels,
                                                  split, replay, policy_dir, log=log)
    lengths = validate(arrays, env_key)
    cfg = ENVS[env_key]
    u = env.unwrapped
    pols = {}
    for lv in levels:
        if lv != "medium-replay":
            _, meta = read_safetensors(policy_file(env_key, lv, policy_dir))
            pols[lv] = {k: meta.get(k) for k in ("algo", "step", "seed", "net", "train_command",
                                                 "versions", "eval")}
    cmd = (f"python {RECORDED_SCRIPT} --env {env_key} --levels {','.join(levels)} "
           f"--split {split} --seed {seed} --steps {steps}")
    attrs = {
        "generator": GENERATOR_NAME, "generator_version": GENERATOR_VERSION,
        "generator_script": f"{RECORDED_SCRIPT} (levels.py, policy_np.py)",
        **{f"{k}_version": v for k, v in library_versions().items()},
        "env_id": cfg["env_id"], "env_name": cfg["env_name"],
        "env_kwargs": json.dumps({**cfg["kwargs"], "max_episode_steps": MAX_EPISODE_STEPS},
                                 sort_keys=True),
        "seed": int(seed), "split": split, "requested_steps": int(steps),
        "n_steps": int(lengths.sum()), "n_episodes": len(episodes),
        "levels": json.dumps(info, sort_keys=True),
        "policies": json.dumps(pols, sort_keys=True),
        "dt": float(u.dt), "frame_skip": int(u.frame_skip),
        "terminate_when_unhealthy": bool(cfg["kwargs"].get("terminate_when_unhealthy", False)),
        "max_episode_steps": MAX_EPISODE_STEPS,
        "observation_layout": ("qpos[1:] ++ clip(qvel,-10,10)" if cfg["clip_qvel"]
                               else "qpos[1:] ++ qvel"),
        "note": ("D4RL-like levels (" + ", ".join(f"{k}: {v['episodes']} episodes, {v['rows']} rows, "
                 f"return {v['return_mean']}, normalised {v['normalised']}"
                 for k, v in info.items()) + ") simulated with MuJoCo (Gymnasium v5 env) by "
                 "the rlsysid generator from trained SB3 policies run in numpy "
                 "(data/policies); D4RL v2 layout; infos/qpos and infos/qvel are the "
                 "simulator state BEFORE step t; infos/level gives each row's level. "
                 f"Regenerate with: {cmd}."),
    }
    write_h5(out, arrays, attrs, episodes, codes_key="infos/level", codes=LEVEL_CODES)
    st = length_stats(lengths)
    st.update({"file": out, "env": env_key, "split": split, "seed": seed, "levels": info,
               "bytes": os.path.getsize(out)})
    print(json.dumps(st))
    env.close()
    return st


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", choices=sorted(ENVS))
    ap.add_argument("--split", default="train")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--steps", type=int, default=10000,
                    help="minimum number of transitions (whole episodes are kept)")
    ap.add_argument("--out", help="output .hdf5 path")
    ap.add_argument("--all", action="store_true",
                    help="regenerate every bundled file under --data-dir with the recorded seeds")
    ap.add_argument("--list", action="store_true", help="with --all: print the commands only")
    ap.add_argument("--levels", help="comma list of D4RL-like levels (random, medium, expert, "
                    "medium-replay): trained policies instead of the scripted ones (levels.py)")
    ap.add_argument("--replay", help="medium-replay source: a training run dir or a replay .npz "
                    "(default data/policies/<env>-medium-replay.npz)")
    ap.add_argument("--policy-dir", help="policy files (default data/policies)")
    ap.add_argument("--make-replay", metavar="RUN",
                    help="write the committed medium-replay subsample of a training run's "
                    "recording (until the medium policy's step) to --out; rows from --steps "
                    "(train) and --test-steps")
    ap.add_argument("--test-steps", type=int, default=0)
    ap.add_argument("--all-levels", action="store_true",
                    help="regenerate every bundled D4RL-like (mixed-level) file")
    ap.add_argument("--data-dir", default=os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "..", "..", "data"))
    args = ap.parse_args(argv)

    if args.all:
        for env_key, split, seed, steps in BUNDLED:
            out = os.path.normpath(os.path.join(args.data_dir, f"{env_key}-{split}-v2.hdf5"))
            if args.list:
                print(f"python lab/datagen/generate.py --env {env_key} --split {split} "
                      f"--seed {seed} --steps {steps} --out {os.path.relpath(out)}")
            else:
                generate_one(env_key, split, seed, steps, out)
        return 0
    if args.make_replay:
        from levels import POLICY_DIR, load_replay, policy_file, save_replay, subsample_replay
        from policy_np import read_safetensors

        _, meta = read_safetensors(policy_file(args.env, "medium", args.policy_dir or POLICY_DIR))
        until = int(meta["step"])
        eps = [e for e in load_replay(args.make_replay) if int(e["step"][-1]) < until]
        sub = subsample_replay(eps, args.steps, args.test_steps, args.seed)
        save_replay(args.out, sub)
        print(json.dumps({"replay": args.out, "recorded_episodes_until_medium": len(eps),
                          "recorded_rows_until_medium": int(sum(len(e["actions"]) for e in eps)),
                          "medium_step": until, "kept_episodes": len(sub),
                          "kept_rows": int(sum(len(e["actions"]) for e in sub)),
                          "bytes": os.path.getsize(args.out)}))
        return 0
    if args.all_levels:
        for env_key, split, seed, steps in BUNDLED_LEVELS:
            out = os.path.normpath(os.path.join(args.data_dir, f"{env_key}-mixed-{split}-v2.hdf5"))
            cmd = (f"python lab/datagen/generate.py --env {env_key} --levels "
                   f"{','.join(dl.LEVELS)} --split {split} --seed {seed} --steps {steps} "
                   f"--out {os.path.relpath(out)}")
            if args.list:
                print(cmd)
            else:
                generate_levels(env_key, split, seed, steps, dl.LEVELS, out, args.replay,
                                args.policy_dir)
        return 0
    if not (args.env and args.seed is not None):
        ap.error("--env and --seed are required (or use --all)")
    if args.levels:
        out = args.out or f"data/{args.env}-{args.levels.replace(',', '-')}-{args.split}-v2.hdf5"
        generate_levels(args.env, args.split, args.seed, args.steps, args.levels.split(","),
                        out, args.replay, args.policy_dir)
        return 0
    out = args.out or f"data/{args.env}-{args.split}-v2.hdf5"
    generate_one(args.env, args.split, args.seed, args.steps, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
