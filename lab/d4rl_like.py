"""What the lab's scripts share about the D4RL-like files, once: the table of the three
systems (dt, Gymnasium id and kwargs, D4RL's reference returns, position names), reading
a D4RL v2 HDF5 file into episodes as rlsysid reads it, the behaviour levels of the
D4RL-like files, and rlsysid's metric (the min-max scaler, the RMSE of the scaled
positions, Z_E).

A script in a folder of lab/ imports it with

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    import d4rl_like as dl  # noqa: E402

The table, `normalised`, `sha256` and `LEVELS` need only the standard library (the
table-writing scripts run with the system python3); the reader and the metric need numpy,
the reader h5py (imported when a file is read).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from dataclasses import dataclass, field

try:
    import numpy as np
except ImportError:  # the standard-library scripts use the table only
    np = None

# ----------------------------------------------------------------------------- the systems


@dataclass(frozen=True)
class Env:
    key: str  # hopper, walker2d, halfcheetah: file names, --env flags
    name: str  # the model files' `env` and the data files' `env_name` attribute
    gym_id: str
    kwargs: dict  # the generator's and the behaviour policies' gym.make kwargs
    dt: float  # frame_skip x the MuJoCo time step (4 x 0.002; 5 x 0.01)
    clip_qvel: bool  # the observation clips qvel to [-10, 10]
    act_dim: int
    qpos_names: tuple
    d4rl_ref: tuple  # D4RL's reference returns (random, expert) of the normalised score

    @property
    def nq(self):
        return len(self.qpos_names)

    @property
    def obs_dim(self):
        """qpos without rootx, then qvel (nv = nq for these systems)."""
        return 2 * self.nq - 1


ENVS = {e.key: e for e in (
    Env("hopper", "Hopper", "Hopper-v5", {"terminate_when_unhealthy": True}, 0.008, True, 3,
        ("rootx", "rootz", "rooty", "thigh", "leg", "foot"), (-20.272305, 3234.3)),
    Env("walker2d", "Walker2d", "Walker2d-v5", {"terminate_when_unhealthy": True}, 0.008, True, 6,
        ("rootx", "rootz", "rooty", "thigh", "leg", "foot", "thigh_left", "leg_left", "foot_left"),
        (1.629008, 4592.3)),
    Env("halfcheetah", "HalfCheetah", "HalfCheetah-v5", {}, 0.05, False, 6,
        ("rootx", "rootz", "rooty", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"),
        (-280.178953, 12135.0)),
)}
ENVS_BY_NAME = {e.name: e for e in ENVS.values()}
# Gymnasium's time limit for all three, which the generator and the policies' training keep
MAX_EPISODE_STEPS = 1000
# the behaviour levels of the D4RL-like files, in the order of their `infos/level` codes
LEVELS = ["random", "medium", "expert", "medium-replay"]


def normalised(env_key, ret):
    """D4RL's normalised score 100 (R - R_random) / (R_expert - R_random)."""
    lo, hi = ENVS[env_key].d4rl_ref
    return 100.0 * (ret - lo) / (hi - lo)


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ----------------------------------------------------------------------------- the files


@dataclass
class Episode:
    name: str  # <file name>#<index of the episode in the file>
    qpos: np.ndarray  # (T, nq) float32: the simulator state before step t
    qvel: np.ndarray  # (T, nv) float32
    act: np.ndarray  # (T, na) float32: the action of step t


@dataclass
class Dataset:
    path: str
    env: str  # a key of ENVS, or "unknown"
    dt: float
    episodes: list
    episodes_in_file: int = field(default=0)
    rows_in_file: int = field(default=0)


def episode_bounds(terminals, timeouts):
    """(start, stop) rows of every episode as rlsysid cuts a D4RL file
    (trainer/src/data/d4rl.rs): an episode ends after every row whose `terminals` or
    `timeouts` flag is set, and at the end of the file."""
    ends = np.flatnonzero(np.logical_or(np.asarray(terminals).reshape(-1).astype(bool),
                                        np.asarray(timeouts).reshape(-1).astype(bool)))
    n = len(np.asarray(terminals).reshape(-1))
    stops = [int(e) + 1 for e in ends]
    if not stops or stops[-1] != n:
        stops.append(n)
    starts = [0] + stops[:-1]
    return [(a, b) for a, b in zip(starts, stops) if b > a]


def env_key(path, attrs):
    """The system of a file, from its attributes or else its name; "unknown" if neither says."""
    for key in ("env_name", "env_id", "env_spec", "dataset_id"):
        if key in attrs:
            v = attrs[key]
            v = (v.decode() if isinstance(v, bytes) else str(v)).lower().replace("-", "").replace("_", "")
            for e in ENVS:
                if e in v:
                    return e
    base = os.path.basename(path).lower()
    for e in ENVS:
        if base.startswith(e):
            return e
    return "unknown"


def read_episodes(path, min_len=2, dt=None):
    """The episodes of a D4RL v2 file as rlsysid reads them: cut by `episode_bounds`,
    episodes of fewer than max(min_len, 2) rows dropped, states and actions as float32 (as
    the core stores them). dt: the argument, else the file's `dt` attribute, else the
    system's."""
    import h5py

    with h5py.File(path, "r") as f:
        qpos = f["infos/qpos"][:].astype(np.float32)
        qvel = f["infos/qvel"][:].astype(np.float32)
        act = f["actions"][:].astype(np.float32)
        bounds = episode_bounds(f["terminals"][:], f["timeouts"][:])
        attrs = dict(f.attrs)
    env = env_key(path, attrs)
    if dt is None:
        dt = float(attrs["dt"]) if "dt" in attrs else (ENVS[env].dt if env in ENVS else None)
        if dt is None:
            sys.exit(f"{path}: no dt attribute and unknown env; pass --dt")
    label = os.path.basename(path)
    episodes = [Episode(f"{label}#{i}", qpos[a:b], qvel[a:b], act[a:b])
                for i, (a, b) in enumerate(bounds) if b - a >= max(min_len, 2)]
    if not episodes:
        sys.exit(f"{path}: no episode has at least {min_len} rows")
    return Dataset(path, env, dt, episodes, len(bounds), len(qpos))


def episode_levels(f):
    """The behaviour level of every episode of an open h5py file (the level of its first
    row, `infos/level`, named by that dataset's `codes` attribute), or None where the file
    has no levels (the scripted-gait files)."""
    if "infos/level" not in f:
        return None
    level = f["infos/level"][()]
    attrs = f["infos/level"].attrs
    codes = json.loads(attrs["codes"]) if "codes" in attrs else {n: i for i, n in enumerate(LEVELS)}
    names = {int(c): n for n, c in codes.items()}
    return [names.get(int(level[a]), str(int(level[a])))
            for a, _ in episode_bounds(f["terminals"][()], f["timeouts"][()])]


def d4rl_arrays(cols, code_key, code_col):
    """The generator's per-row columns as the arrays of a D4RL v2 file, in the file's order
    and dtypes (docs/method.md §1), with the rows' policy or level code under `code_key`."""
    return {
        "observations": np.asarray(cols["observations"], dtype=np.float32),
        "actions": np.asarray(cols["actions"], dtype=np.float32),
        "rewards": np.asarray(cols["rewards"], dtype=np.float32),
        "terminals": np.asarray(cols["terminals"], dtype=bool),
        "timeouts": np.asarray(cols["timeouts"], dtype=bool),
        "next_observations": np.asarray(cols["next_observations"], dtype=np.float32),
        "infos/qpos": np.asarray(cols["qpos"], dtype=np.float64),
        "infos/qvel": np.asarray(cols["qvel"], dtype=np.float64),
        "infos/action_log_probs": np.asarray(cols["logp"], dtype=np.float64),
        code_key: np.asarray(cols[code_col], dtype=np.int8),
    }


# ----------------------------------------------------------------------------- the metric


class MinMaxScaler:
    """shared/src/model/scaler.rs with the [-1, 1] range: x' = -1 + (x - min) * gain,
    gain = 2 / (max - min), all in float32."""

    def __init__(self, mn, mx):
        self.min = np.asarray(mn, np.float32)
        self.max = np.asarray(mx, np.float32)
        span = self.max - self.min
        self.gain = (np.float32(2.0) / np.where(span > 0, span, np.float32(1.0))).astype(np.float32)

    @classmethod
    def fit(cls, rows):
        """Fitted on `rows`, then MinMaxScaler::widen_constant: a span of 0 (or one too small
        for a finite gain) becomes 1."""
        f32 = np.float32
        mn, mx = rows.min(0).astype(f32), rows.max(0).astype(f32)
        with np.errstate(divide="ignore", over="ignore"):
            span = mx - mn
            ok = (span > 0) & np.isfinite(f32(2.0) / np.where(span > 0, span, f32(1.0)))
        up = mn + f32(1.0)
        mx = np.where(ok, mx, np.where(np.isfinite(up) & (up > mn), up, np.nextafter(mn, f32(np.inf)))).astype(f32)
        return cls(mn, mx)

    def scale(self, x):
        return (np.float32(-1.0) + (np.asarray(x, np.float32) - self.min) * self.gain).astype(np.float32)

    def to_json(self):
        return {"min": [float(v) for v in self.min], "max": [float(v) for v in self.max], "range": "minus_one_one"}


def rmse(y, yh):
    """shared/src/engine/metrics.rs::rmse: per-variable RMSE over the rows, then the root
    of their mean square (float64)."""
    e = y.astype(np.float64) - yh.astype(np.float64)
    per = np.sqrt((e * e).sum(0) / max(len(y), 1))
    return float(np.sqrt((per * per).sum() / y.shape[1]))


def episode_rmse(true_qpos, pred_qpos, scaler):
    """An episode's RMSE as `rlsysid eval` reports it: the scaled qpos of rows 1..T-1 (row 0
    is the truth), all nq positions; inf where a prediction is not finite."""
    if not np.all(np.isfinite(pred_qpos[1:])):
        return math.inf
    r = rmse(scaler.scale(true_qpos[1:]), scaler.scale(pred_qpos[1:]))
    return r if math.isfinite(r) else math.inf


FLAT = 1e-14


def pearson_distance(a, b):
    """1 - the correlation of two series, in [0, 2]; flat series as metrics.rs treats them."""
    n = len(a)
    if n < 2:
        return 0.0 if np.array_equal(a, b) else 1.0
    da, db = a - a.mean(), b - b.mean()
    sab, saa, sbb = float((da * db).sum()), float((da * da).sum()), float((db * db).sum())
    fa, fb = saa / n <= FLAT, sbb / n <= FLAT
    if fa and fb:
        return 0.0
    if fa or fb:
        return 1.0
    return min(max(1.0 - sab / (math.sqrt(saa) * math.sqrt(sbb)), 0.0), 2.0)


def kl_series(a, b, bins=10, pc=0.5):
    """KL divergence of the two series' histograms (shared bins, pseudo-count pc)."""
    lo = min(a.min(), b.min())
    hi = max(a.max(), b.max())
    if hi - lo <= 1e-12 or math.isnan(hi) or math.isnan(lo) or bins == 0:
        return 0.0

    def hist(s):
        k = np.minimum(((s - lo) / (hi - lo) * bins).astype(np.int64), bins - 1)
        c = np.bincount(k, minlength=bins).astype(np.float64)
        return (c + pc) / (len(s) + bins * pc)

    p, q = hist(a), hist(b)
    m = p > 0
    return float((p[m] * np.log(p[m] / q[m])).sum())


def z_e(y, yh, bins=10, pc=0.5):
    """Z_E = (1 + L2)(1 + corr)(1 + KL) of two trajectories (n x d, scaled), eq. (15)."""
    y, yh = y.astype(np.float64), yh.astype(np.float64)
    d = y.shape[1]
    l2 = float(((y - yh) ** 2).sum()) / d
    dy, dyh = np.diff(y, axis=0), np.diff(yh, axis=0)
    corr = sum(pearson_distance(dy[:, j], dyh[:, j]) for j in range(d)) / d
    kl = sum(kl_series(y[:, j], yh[:, j], bins, pc) for j in range(d)) / d
    return (1.0 + l2) * (1.0 + corr) * (1.0 + kl)
