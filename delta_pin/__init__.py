"""delta-pin: exact closed-chain Delta dynamics through Pinocchio, and checkable controllers.

The public names (docs/conventions.md) are stable::

    from delta_pin import DeltaParameters, FrictionParameters, DeltaModel
"""

from importlib import metadata as _metadata

from .analysis.validation import validate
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
from .robot.codourey import CodoureyModel
from .robot.kinematics import DeltaGeometry
from .robot.loading import load_robot
from .robot.model import DeltaModel, DeltaState
from .robot.parameters import DeltaParameters, FrictionParameters
from .robot.serial import SerialModel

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
    "load_robot",
    "validate",
]
