"""rlsysid: learned forward models of MuJoCo systems (Hopper, Walker2d, HalfCheetah).

The core crate's code, compiled: the same file validation, rollout engine and Gymnasium
v5 reward as the ``rlsysid`` CLI and the browser playground.

>>> import rlsysid
>>> model = rlsysid.load("data/models/hopper-mixed-rollout.safetensors")
>>> qpos, qvel = model.rollout(qpos0, qvel0, actions)      # open loop, (H + 1) rows
>>> qpos1, qvel1 = model.step(qpos, qvel, action)           # batched one-step (window-1 models)
>>> eps = rlsysid.load("data/models/hopper-test-episodes.safetensors")
>>> r = model.rollout_episode(eps, 0, h=50)                 # what `rlsysid eval` scores
>>> r.rmse, r.qpos.shape

``rlsysid.gym.LearnedEnv`` is a ``gymnasium.Env`` stepped by a model.
"""

from __future__ import annotations

import os
from typing import Union

from ._rlsysid import (
    EnsembleModel as Ensemble,
    EnsembleResult,
    Episodes,
    MAX_ABS_VALUE,
    MAX_CALL_BYTES,
    FileError,
    FormatError,
    Model,
    ModelStepper,
    Policy,
    Rollout,
    Task,
    __version__,
    simulate,
)
from . import _rlsysid

__all__ = [
    "load",
    "Model",
    "Ensemble",
    "Episodes",
    "Rollout",
    "EnsembleResult",
    "Task",
    "ModelStepper",
    "Policy",
    "simulate",
    "FileError",
    "FormatError",
    "MAX_ABS_VALUE",
    "MAX_CALL_BYTES",
    "__version__",
]


def load(path: Union[str, os.PathLike]) -> Union[Model, Ensemble, Episodes]:
    """Reads a model, ensemble or episode file (safetensors with rlsysid metadata).

    The kind is read from the file's metadata. The file is checked as the CLI checks it
    (regular file, at most 1 GiB, safetensors, metadata, tensor shapes, finite values);
    a path that cannot be read raises :class:`FileError` (an ``OSError``), anything
    else the core refuses :class:`FormatError` (a ``ValueError``), with a one-line
    reason.
    """
    _kind, obj = _rlsysid.load(os.fspath(path))
    return obj
