"""Controllers sharing one interface, each kind declared beside its law.

Importing this package registers the built-in kinds, in this order: PD, computed torque,
the virtual sensor, then one per built-in estimator; the imports below keep that order.
"""

# isort: off
from ..declarations import param
from .base import Controller, DirtyDerivative
from .pd import PDController, PDGains
from .computed_torque import ComputedTorqueController, ComputedTorqueParameters
from .compensated import CompensatedPD, CompensationParameters
from .virtual_sensor import VirtualSensorController, VirtualSensorParameters
from .estimator_kinds import EstimatorParameters
from .catalogue import NAMED, named_spec
from .context import ControllerContext
from .registry import KINDS, ControllerKind, ControllerSpec, register_kind
# isort: on

__all__ = ["KINDS", "NAMED", "CompensatedPD", "CompensationParameters",
           "ComputedTorqueController", "ComputedTorqueParameters", "Controller",
           "ControllerContext", "ControllerKind", "ControllerSpec", "DirtyDerivative",
           "EstimatorParameters", "PDController", "PDGains", "VirtualSensorController",
           "VirtualSensorParameters", "named_spec", "param", "register_kind"]
