"""Controllers sharing one interface: PD, the virtual sensor, computed torque."""

from .base import Controller, DirtyDerivative, PDGains
from .computed_torque import ComputedTorqueController
from .pd import PDController
from .virtual_sensor import CompensatedPD, VirtualSensorController

__all__ = ["CompensatedPD", "ComputedTorqueController", "Controller", "DirtyDerivative",
           "PDController", "PDGains", "VirtualSensorController"]
