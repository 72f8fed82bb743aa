"""A serial arm as a plant: ABA plus friction, by the same RK4 scheme as the Delta's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ParameterError
from ..robot.parameters import FrictionParameters
from ..robot.serial import SerialModel
from .plant import RK4Plant


class SerialPlant(RK4Plant):
    """A serial arm as a plant: ABA plus friction, by the same RK4 scheme as the Delta's.

    Args:
        model: the arm.
        friction: one coefficient per joint of the arm.

    """

    def __init__(self, model: SerialModel, friction: FrictionParameters) -> None:
        if friction.n_joints != model.n_joints:
            raise ParameterError("friction", friction.n_joints,
                                 f"{model.n_joints} values per coefficient for {model.source}")
        self.model = model
        self._act = model.idx_act
        self._init_friction(friction)

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ABA under ``tau`` minus friction."""
        return pin.aba(self.model.model, self.model.data, q, v, tau - self.friction_torque(v))

    def project(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """A tree has no closures: nothing to project."""
        return q, v, 0.0

    def platform_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position [m]."""
        return self.model.end_effector_position(q)
