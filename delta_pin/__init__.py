"""delta-pin: exact closed-chain Delta dynamics through Pinocchio, and checkable controllers.

The public names (docs/conventions.md) are stable::

    from delta_pin import DeltaParameters, FrictionParameters, DeltaModel
"""

from importlib import metadata as _metadata

from .codourey import CodoureyModel
from .exceptions import (
    AssemblyError,
    DeltaPinError,
    ModelError,
    NonFiniteError,
    ParameterError,
    SimulationError,
    SingularConfigurationError,
    TrajectoryError,
    UnreachableError,
)
from .kinematics import DeltaGeometry
from .model import DeltaModel, DeltaState
from .parameters import DeltaParameters, FrictionParameters
from .serial import SerialModel
from .validation import validate

try:  # the version lives once, in pyproject.toml
    __version__ = _metadata.version("delta-pin")
except _metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree
    __version__ = "unknown"

__all__ = [
    "AssemblyError",
    "CodoureyModel",
    "DeltaGeometry",
    "DeltaModel",
    "DeltaParameters",
    "DeltaPinError",
    "DeltaState",
    "FrictionParameters",
    "ModelError",
    "NonFiniteError",
    "ParameterError",
    "SerialModel",
    "SimulationError",
    "SingularConfigurationError",
    "TrajectoryError",
    "UnreachableError",
    "__version__",
    "validate",
]
