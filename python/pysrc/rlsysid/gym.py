"""Gymnasium environments stepped by a learned forward model.

:class:`LearnedEnv` is a ``gymnasium.Env`` with the observation and action layout of the
real ``Hopper-v5``, ``Walker2d-v5`` or ``HalfCheetah-v5`` (so a policy trained in one runs
in the other unchanged), whose step is the model's one-step prediction and whose reward
and termination are the core's definitions of the v5 ones (``rlsysid.Task``). Episodes
start from states drawn from a dataset and are truncated after ``max_episode_steps``
(1000, the registered time limit). :class:`LearnedVecEnv` is the same over N states at
once, one batched model step per call (``gymnasium.vector.VectorEnv``, same-step
autoreset).

The model must be Markov (window 1: the ``rollout`` learner's models, e.g. the shipped
``data/models/*-rollout.safetensors``). The environment steps the model's own state; a
model's hedge (which blends its rollout with hold and the mean by the steps since a reset)
changes only what rollouts report, not the state, and is not used here.
"""

from __future__ import annotations

import operator
import os
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
    from gymnasium.vector import VectorEnv
    from gymnasium.vector.utils import batch_space
except ImportError as e:  # pragma: no cover - the message is the point
    raise ImportError("rlsysid.gym needs gymnasium: pip install gymnasium (or rlsysid[gym])") from e
try:  # gymnasium >= 1.1 names the autoreset modes; 1.0 has none
    from gymnasium.vector import AutoresetMode

    _SAME_STEP: Any = AutoresetMode.SAME_STEP
except ImportError:  # pragma: no cover - depends on the installed gymnasium
    _SAME_STEP = "SameStep"

from . import Episodes, FormatError, Model, ModelStepper, Task, _rlsysid, load

__all__ = ["LearnedEnv", "LearnedVecEnv", "start_states"]

ModelLike = Union[Model, str, os.PathLike]
DataLike = Union[Episodes, str, os.PathLike, Tuple[np.ndarray, np.ndarray]]


def _model(model: ModelLike) -> Model:
    if isinstance(model, Model):
        return model
    m = load(model)
    if not isinstance(m, Model):
        raise FormatError(f"{os.fspath(model)} is not a model file (it holds {type(m).__name__})")
    return m


def _integer(name: str, value: Any, low: int) -> int:
    """`value` as an int >= `low`; a float (2.7), a bool or a string is refused, not rounded."""
    if isinstance(value, bool):
        raise TypeError(f"{name} must be an integer, not a bool ({value!r})")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an integer, not {type(value).__name__} ({value!r})") from None
    if v < low:
        raise ValueError(f"{name} must be an integer >= {low}, not {v}")
    return v


def _seed(name: str, seed: Any) -> Optional[int]:
    """A reset's seed: None or an integer >= 0 (what ``np.random.default_rng`` takes)."""
    return None if seed is None else _integer(name, seed, 0)


def _steps_limit(max_episode_steps: Any) -> Optional[int]:
    return None if max_episode_steps is None else _integer("max_episode_steps", max_episode_steps, 1)


def start_states(data: DataLike, env: str, starts: str = "initial") -> Tuple[np.ndarray, np.ndarray]:
    """Start states (qpos (K, nq), qvel (K, nv), float32) from a dataset.

    ``data``: an HDF5 file in the D4RL layout (``infos/qpos``, ``infos/qvel``,
    ``terminals``, ``timeouts``; read with h5py), an episode file (``.safetensors``,
    ``rlsysid export``) or loaded :class:`rlsysid.Episodes`, or a tuple of arrays
    (qpos, qvel). ``starts``: ``"initial"`` (the first row of every episode: the real
    env's reset distribution) or ``"any"`` (every row, as MBPO starts its rollouts).
    """
    if starts not in ("initial", "any"):
        raise ValueError(f"starts must be 'initial' or 'any', not {starts!r}")
    task = Task(env)
    nq, nv = task.nq, task.nv
    if isinstance(data, tuple):
        q, v = (np.asarray(x, dtype=np.float32) for x in data)
        q, v = np.atleast_2d(q), np.atleast_2d(v)
    else:
        if not isinstance(data, Episodes):
            path = os.fspath(data)
            if path.endswith(".safetensors"):
                data = load(path)
                if not isinstance(data, Episodes):
                    raise FormatError(f"{path} is not an episode file (it holds {type(data).__name__})")
            else:
                q, v = _hdf5_starts(path, task, starts)
                data = None
        if data is not None:
            if data.env != task.env:
                raise FormatError(f"mismatch: the model is for {task.env} but the episodes are {data.env}")
            qs, vs = [], []
            for i in range(len(data)):
                eq, ev, _ = data.episode(i)
                qs.append(eq[:1] if starts == "initial" else eq)
                vs.append(ev[:1] if starts == "initial" else ev)
            q, v = np.concatenate(qs), np.concatenate(vs)
    if q.ndim != 2 or q.shape[1] != nq or v.shape != (len(q), nv) or len(q) == 0:
        raise FormatError(
            f"start states of shapes {q.shape} and {v.shape}; expected (K, {nq}) and (K, {nv}) with K ≥ 1 for {task.env}"
        )
    # the bounds every state argument is held to, checked by the same code
    _rlsysid.check_values("start qpos", q)
    _rlsysid.check_values("start qvel", v)
    return np.ascontiguousarray(q), np.ascontiguousarray(v)


def _hdf5_starts(path: str, task: Task, starts: str) -> Tuple[np.ndarray, np.ndarray]:
    try:
        import h5py
    except ImportError as e:
        raise ImportError("start states from an HDF5 file need h5py: pip install h5py") from e
    with h5py.File(path, "r") as f:
        name = f.attrs.get("env_name", f.attrs.get("env_id", None))
        if isinstance(name, bytes):
            name = name.decode()
        if name is not None and _known(str(name)) and Task(str(name)).env != task.env:
            raise FormatError(f"mismatch: the model is for {task.env} but {path} is {name}")
        for key in ("infos/qpos", "infos/qvel"):
            if key not in f:
                raise FormatError(f"{path} has no `{key}`: the learned env needs the simulator state (D4RL v2 layout)")
        q = np.asarray(f["infos/qpos"][...], dtype=np.float32)
        v = np.asarray(f["infos/qvel"][...], dtype=np.float32)
        if starts == "initial":
            ends = np.zeros(len(q), dtype=bool)
            for key in ("terminals", "timeouts"):
                if key in f:
                    ends |= np.asarray(f[key][...], dtype=bool).reshape(-1)
            first = np.concatenate([[0], np.nonzero(ends[:-1])[0] + 1])
            q, v = q[first], v[first]
    return q, v


def _known(name: str) -> bool:
    try:
        Task(name)
        return True
    except ValueError:
        return False


def _spaces(task: Task) -> Tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, shape=(task.obs_dim,), dtype=np.float64)
    act = spaces.Box(-1.0, 1.0, shape=(task.na,), dtype=np.float32)
    return obs, act


class LearnedEnv(gym.Env):
    """A ``gymnasium.Env`` whose step is a learned forward model.

    Args:
        model: a Markov :class:`rlsysid.Model` (window 1) or the path of its file.
        data: where start states are drawn from (see :func:`start_states`).
        starts: ``"initial"`` (episodes' first rows) or ``"any"`` (every row).
        max_episode_steps: truncation after this many steps (1000 as the real envs), or None.

    Observation, action, reward and termination as the real ``<Env>-v5`` (the step's
    ``info`` is empty; the state is :meth:`state`).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        model: ModelLike,
        data: DataLike,
        *,
        starts: str = "initial",
        max_episode_steps: Optional[int] = 1000,
    ):
        self.model = _model(model)
        self.task = Task(self.model.env)
        self._q0, self._v0 = start_states(data, self.model.env, starts)
        self._stepper = ModelStepper(self.model, 1)
        self.observation_space, self.action_space = _spaces(self.task)
        self.max_episode_steps = _steps_limit(max_episode_steps)
        self._t = 0
        # the stepper's state is all zeros until the first reset: stepping it is an error
        self._needs_reset = True

    @property
    def spec_id(self) -> str:
        """The real env this one stands in for ("Hopper-v5", ...)."""
        return self.task.gym_id

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=_seed("seed", seed))
        i = int(self.np_random.integers(len(self._q0)))
        obs = self._stepper.set_state(self._q0[i], self._v0[i], 0)
        self._t = 0
        self._needs_reset = False
        return obs, {"start_index": i}

    def step(self, action):
        _check_reset(self._needs_reset)
        a = np.asarray(action, dtype=np.float32).reshape(1, -1)
        obs, reward, terminated = self._stepper.step(a)
        self._t += 1
        truncated = self.max_episode_steps is not None and self._t >= self.max_episode_steps
        r = float(reward[0])
        return obs[0], r, bool(terminated[0]), bool(truncated), {}

    def state(self) -> Tuple[np.ndarray, np.ndarray]:
        """The current (qpos, qvel) of the model's state."""
        q, v = self._stepper.state()
        return q[0], v[0]

    def set_state(self, qpos, qvel) -> np.ndarray:
        """Sets the state and returns its observation (a state set by hand can be stepped
        without a reset)."""
        obs = self._stepper.set_state(np.asarray(qpos, np.float32), np.asarray(qvel, np.float32), 0)
        self._needs_reset = False
        return obs


def _check_reset(needed: bool) -> None:
    if needed:
        raise gym.error.ResetNeeded("call reset() before step(): the environment has no state yet")


class LearnedVecEnv(VectorEnv):
    """N copies of :class:`LearnedEnv` stepped by one batched model call.

    Same-step autoreset: a sub-env that terminates or is truncated is reset inside the
    same ``step``, which returns the new episode's first observation; the last observation
    of the finished episode is in ``info["final_obs"]`` (mask ``info["_final_obs"]``).
    """

    metadata = {"render_modes": [], "autoreset_mode": _SAME_STEP}

    def __init__(
        self,
        model: ModelLike,
        data: DataLike,
        num_envs: int,
        *,
        starts: str = "initial",
        max_episode_steps: Optional[int] = 1000,
    ):
        self.model = _model(model)
        self.task = Task(self.model.env)
        self._q0, self._v0 = start_states(data, self.model.env, starts)
        self.num_envs = _integer("num_envs", num_envs, 1)
        self._stepper = ModelStepper(self.model, self.num_envs)
        self.single_observation_space, self.single_action_space = _spaces(self.task)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.max_episode_steps = _steps_limit(max_episode_steps)
        self._t = np.zeros(self.num_envs, dtype=np.int64)
        self._np_random: Optional[np.random.Generator] = None
        # the stepper's states are all zeros until the first reset: stepping them is an error
        self._needs_reset = True

    def reset(self, *, seed: Optional[Union[int, Sequence[Optional[int]]]] = None, options: Optional[dict] = None):
        """Draws every sub-env's start. ``seed``: None, an integer, or a list of
        ``num_envs`` integers (or None) of which the first seeds the one generator all
        sub-envs draw from."""
        seed = self._vec_seed(seed)
        if seed is not None or self._np_random is None:
            self._np_random, _ = gym.utils.seeding.np_random(seed)
        idx = self._np_random.integers(len(self._q0), size=self.num_envs)
        obs = self._stepper.set_state(self._q0[idx], self._v0[idx])
        self._t[:] = 0
        self._needs_reset = False
        return obs, {}

    def _vec_seed(self, seed: Any) -> Optional[int]:
        if not isinstance(seed, (list, tuple)):
            return _seed("seed", seed)
        if len(seed) != self.num_envs:
            raise ValueError(f"seed is a list of {len(seed)}; a list must hold one seed per sub-env ({self.num_envs})")
        return [_seed(f"seed[{i}]", s) for i, s in enumerate(seed)][0]

    def step(self, actions):
        _check_reset(self._needs_reset)
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        obs, rewards, terminated = self._stepper.step(a)
        self._t += 1
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = (self._t >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        info: dict[str, Any] = {}
        if done.any():
            info["final_obs"] = np.where(done[:, None], obs, 0.0)
            info["_final_obs"] = done.copy()
            for i in np.nonzero(done)[0]:
                k = int(self._np_random.integers(len(self._q0)))
                obs[i] = self._stepper.set_state(self._q0[k], self._v0[k], int(i))
                self._t[i] = 0
        return obs, rewards, terminated, truncated, info
