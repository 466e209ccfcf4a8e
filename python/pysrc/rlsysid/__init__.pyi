from os import PathLike
from typing import Union

from ._rlsysid import EnsembleModel as Ensemble
from ._rlsysid import (
    EnsembleResult as EnsembleResult,
    Episodes as Episodes,
    FileError as FileError,
    FormatError as FormatError,
    MAX_ABS_VALUE as MAX_ABS_VALUE,
    MAX_CALL_BYTES as MAX_CALL_BYTES,
    Model as Model,
    ModelStepper as ModelStepper,
    Policy as Policy,
    Rollout as Rollout,
    Task as Task,
    __version__ as __version__,
    simulate as simulate,
)

def load(path: Union[str, PathLike]) -> Union[Model, Ensemble, Episodes]:
    """Reads a model, ensemble or episode file; FileError (OSError) or FormatError (ValueError) on failure."""
