"""Typed stubs of the compiled module (python/src/*.rs), written by hand and checked against
it, both ways, by python/tests/test_stubs.py: every public class, function, method,
property and constant, with its parameters. The aliases below are stub-only (private)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_ArrayLike = npt.ArrayLike
_F32 = npt.NDArray[np.float32]
_F64 = npt.NDArray[np.float64]
_Bools = npt.NDArray[np.bool_]

__version__: str
MAX_ABS_VALUE: float
"""The largest magnitude of a state or action value any call takes (1e6, the core's)."""
MAX_CALL_BYTES: int
"""The most bytes one call allocates for buffers sized from its arguments (1 GiB);
beyond it a MemoryError names the size."""

class FileError(OSError):
    """A path that cannot be read as a model, ensemble or episode file."""

class FormatError(ValueError):
    """A file, array or argument the core refuses (one-line reason)."""

class Rollout:
    """A finished rollout of one episode and its metrics (as `rlsysid eval` reports them)."""

    @property
    def qpos(self) -> _F32:
        """Predicted positions (T, nq); row 0 the truth."""
    @property
    def qvel(self) -> _F32:
        """Predicted velocities (T, nv)."""
    @property
    def horizon(self) -> int: ...
    @property
    def resets(self) -> List[int]:
        """Rows where the prediction restarts from the truth: 0, h, 2h, ..."""
    @property
    def rmse(self) -> float:
        """RMSE over the scaled targets, rows 1..T."""
    @property
    def rmse_per_var(self) -> _F64: ...
    @property
    def rollout_rewards(self) -> _F64:
        """Per segment, 1 - Z_E."""
    @property
    def mean_rollout_reward(self) -> float: ...
    @property
    def mean_sparse_similarity(self) -> float: ...
    def to_json(self) -> str: ...
    def __repr__(self) -> str: ...

class EnsembleResult:
    """An ensemble's rollout of one episode."""

    @property
    def mean(self) -> Rollout:
        """The members' mean, scored as one rollout."""
    @property
    def spread(self) -> _F32:
        """Band half-width (T, nq): population std of the members x spread_scale."""
    @property
    def spread_scale(self) -> float: ...
    @property
    def members(self) -> List[Rollout]: ...

class Episodes:
    """Recorded episodes (an episode file, as `rlsysid export` writes)."""

    @staticmethod
    def from_bytes(bytes: bytes) -> Episodes: ...
    @staticmethod
    def from_arrays(env: str, episodes: Sequence[Tuple[_ArrayLike, _ArrayLike, _ArrayLike]]) -> Episodes:
        """Episodes of `env` from (qpos (T, nq), qvel (T, nv), actions (T, na)) arrays."""
    @property
    def env(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def lengths(self) -> List[int]: ...
    @property
    def names(self) -> List[str]: ...
    def episode(self, index: int) -> Tuple[_F32, _F32, _F32]:
        """(qpos (T, nq), qvel (T, nv), actions (T, na))."""
    def __len__(self) -> int: ...
    def __repr__(self) -> str: ...

class Model:
    """A forward model (a model file)."""

    @staticmethod
    def from_bytes(bytes: bytes) -> Model: ...
    @property
    def env(self) -> str:
        """"Hopper", "Walker2d" or "HalfCheetah"."""
    @property
    def algorithm(self) -> str: ...
    @property
    def window(self) -> int:
        """Rows of the input window; 1 is a Markov model, which `step` needs."""
    @property
    def dt(self) -> float: ...
    @property
    def nq(self) -> int: ...
    @property
    def nv(self) -> int: ...
    @property
    def na(self) -> int: ...
    @property
    def qpos_names(self) -> List[str]: ...
    @property
    def qvel_names(self) -> List[str]: ...
    @property
    def action_names(self) -> List[str]: ...
    @property
    def has_hedge(self) -> bool:
        """Whether rollouts report hedged positions (the state itself is never hedged)."""
    def metadata_json(self) -> str: ...
    def rollout(self, qpos0: _ArrayLike, qvel0: _ArrayLike, actions: _ArrayLike) -> Tuple[_F32, _F32]:
        """Open-loop rollout(s): qpos0 (nq,) | (N, nq), qvel0 (nv,) | (N, nv), actions
        (H, na) | (N, H, na) -> (qpos, qvel) of H + 1 rows (row 0 the start; positions
        hedged where the model has a hedge, as the engine reports them)."""
    def step(self, qpos: _ArrayLike, qvel: _ArrayLike, action: _ArrayLike) -> Tuple[_F32, _F32]:
        """One step of a window-1 model from (nq,) | (N, nq) states: the next (qpos, qvel)."""
    def rollout_episode(self, episodes: Episodes, index: int, h: int) -> Rollout:
        """The core's rollout engine over one episode, reset to the truth every h rows."""
    def __repr__(self) -> str: ...

class EnsembleModel:
    """A PETS-style ensemble (an ensemble file); exported as `rlsysid.Ensemble`."""

    @staticmethod
    def from_bytes(bytes: bytes) -> EnsembleModel: ...
    @property
    def members(self) -> List[Model]: ...
    @property
    def spread_scale(self) -> float: ...
    @property
    def env(self) -> str: ...
    @property
    def dt(self) -> float: ...
    def __len__(self) -> int: ...
    def rollout_episode(self, episodes: Episodes, index: int, h: int) -> EnsembleResult: ...
    def __repr__(self) -> str: ...

class Task:
    """The Gymnasium v5 reward, termination and observation of a system."""

    def __init__(self, env: str) -> None: ...
    @property
    def env(self) -> str: ...
    @property
    def gym_id(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def nq(self) -> int:
        """Number of positions (qpos) of the system."""
    @property
    def nv(self) -> int:
        """Number of velocities (qvel) of the system."""
    @property
    def na(self) -> int:
        """Number of action dimensions of the system."""
    @property
    def obs_dim(self) -> int: ...
    @property
    def terminate_when_unhealthy(self) -> bool: ...
    def score(
        self, qpos_before: _ArrayLike, qpos_after: _ArrayLike, qvel_after: _ArrayLike, actions: _ArrayLike
    ) -> Tuple[_F64, _Bools, _F64]:
        """(rewards (N,), terminated (N,), observations (N, obs_dim)) of N transitions."""

class ModelStepper:
    """N states of a system stepped by a window-1 model, scored by the v5 task. Safe to
    share between threads: concurrent calls run one after another."""

    def __init__(self, model: Model, n: int) -> None:
        """n >= 1 states; MemoryError when they and a step of them need more than MAX_CALL_BYTES."""
    @property
    def n(self) -> int: ...
    def set_state(self, qpos: _ArrayLike, qvel: _ArrayLike, i: Optional[int] = None) -> _F64: ...
    def state(self) -> Tuple[_F32, _F32]: ...
    def step(self, actions: _ArrayLike) -> Tuple[_F64, _F64, _Bools]:
        """(observations (N, obs_dim), rewards (N,), terminated (N,))."""

class Policy:
    """A deterministic control policy of data/policies/ (an SB3 SAC or PPO actor)."""

    @staticmethod
    def read(path: Union[str, PathLike]) -> Policy: ...
    @staticmethod
    def from_bytes(bytes: bytes) -> Policy: ...
    @property
    def env(self) -> str: ...
    @property
    def algo(self) -> str:
        """"sac" or "ppo"."""
    @property
    def level(self) -> Optional[str]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    def act(self, obs: npt.NDArray[np.float64]) -> _F64:
        """The deterministic action (act_dim,) of one observation (obs_dim,), float64."""
    def __repr__(self) -> str: ...

def simulate(
    model: Union[Model, EnsembleModel],
    policy: Policy,
    qpos0: _ArrayLike,
    qvel0: _ArrayLike,
    max_steps: int = 1000,
) -> Dict[str, Any]:
    """The policy driving a window-1 model (or every ensemble member) closed-loop from one
    start state until the health rule calls a predicted state unhealthy or max_steps: a
    dict of qpos (T + 1, nq), qvel (T + 1, nv), actions (T, na), rewards (T,),
    disagreement (T,; empty for one model), terminated, return."""

def load(path: Union[str, PathLike]) -> Tuple[str, Union[Model, EnsembleModel, Episodes]]: ...
def check_values(name: str, values: _ArrayLike) -> None:
    """Refuses (FormatError naming `name` and the index) a value that is NaN, infinite or
    beyond +-MAX_ABS_VALUE, as every state and action argument is checked."""
