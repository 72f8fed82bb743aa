"""The contract of a robot model: what a simulation, a study and the validator read.

:class:`~delta_pin.robot.model.DeltaModel` (the closed chain) and
:class:`~delta_pin.robot.serial.SerialModel` (a serial arm) both meet it; a user's own
model may too. :func:`check_robot_model` refuses, in one line, an object that lacks part of
it, before a run is built.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import ParameterError


@runtime_checkable
class RobotModel(Protocol):
    """Reduced dynamics in the actuated joints, and the full state of the tree.

    Attributes:
        source: where the model came from (a path, or ``generated:<mass model>``).
        known_inertia: I of Eq. (3), (n, n) diagonal [kg m^2].
        idx_act: the actuated joints' indices in the tree's configuration (n,).

    """

    source: str

    @property
    def known_inertia(self) -> np.ndarray: ...

    @property
    def idx_act(self) -> np.ndarray: ...

    def full_state(self, theta: np.ndarray, theta_dot: np.ndarray | None = None): ...

    def dynamics(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def forward_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray, tau: np.ndarray
                         ) -> np.ndarray: ...

    def inverse_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray,
                         theta_ddot: np.ndarray) -> np.ndarray: ...


#: The members of :class:`RobotModel`, in the order an error lists them.
ROBOT_MODEL_MEMBERS = ("source", "known_inertia", "idx_act", "full_state", "dynamics",
                       "forward_dynamics", "inverse_dynamics")


def check_robot_model(model: object, where: str = "model") -> None:
    """Refuse an object that is not a :class:`RobotModel`, naming what it lacks.

    Raises:
        ParameterError: naming the missing members.

    """
    missing = [m for m in ROBOT_MODEL_MEMBERS if not hasattr(model, m)]
    if missing:
        raise ParameterError(where, type(model).__name__,
                             "a robot model (delta_pin.robot.contract.RobotModel); it lacks "
                             + ", ".join(missing))
