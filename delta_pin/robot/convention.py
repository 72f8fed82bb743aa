"""A robot's own joint angles against the model's: theta = sign q + offset, per joint."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError
from ..io.logs import JointLog


@dataclass(frozen=True)
class JointConvention:
    """A robot's own joint angles q against the model's theta: theta = sign q + offset.

    Per joint, ``sign`` is +1 or -1 and ``offset`` [rad]. The model's convention (theta = 0
    with the upper arm horizontal, theta > 0 turning it down; docs/conventions.md) is the
    identity. Rates and accelerations scale by the sign; torques too (the power
    tau_model theta_dot = tau q_dot is the same).
    """

    sign: tuple[float, float, float] = (1.0, 1.0, 1.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("sign", "offset"):
            value = getattr(self, name)
            if not isinstance(value, list | tuple | np.ndarray) or len(value) != 3:
                raise ParameterError(f"joint_{name}", value, "three values, one per joint")
        sign = tuple(float(s) if not isinstance(s, bool) else s for s in self.sign)
        if any(s not in (1.0, -1.0) or isinstance(s, bool) for s in sign):
            raise ParameterError("joint_sign", list(self.sign), "+1 or -1 for each joint")
        offset = []
        for i, x in enumerate(self.offset):
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise ParameterError(f"joint_offset[{i}]", x, "a finite angle in rad")
            offset.append(float(x))
        object.__setattr__(self, "sign", sign)
        object.__setattr__(self, "offset", tuple(offset))

    @property
    def is_identity(self) -> bool:
        """True for the model's own convention."""
        return self.sign == (1.0, 1.0, 1.0) and self.offset == (0.0, 0.0, 0.0)

    def to_model(self, q: np.ndarray) -> np.ndarray:
        """The model's angles of the robot's ``q`` (..., 3) [rad].

        The identity passes any number of joints through (a serial arm's six, say).
        """
        if self.is_identity:
            return np.asarray(q, dtype=float)
        return np.asarray(self.sign) * np.asarray(q, dtype=float) + np.asarray(self.offset)

    def from_model(self, theta: np.ndarray) -> np.ndarray:
        """The robot's angles of the model's ``theta`` (..., 3) [rad]."""
        if self.is_identity:
            return np.asarray(theta, dtype=float)
        return np.asarray(self.sign) * (np.asarray(theta, dtype=float) - np.asarray(self.offset))

    def scale(self, x: np.ndarray) -> np.ndarray:
        """A rate, acceleration or torque (..., 3) from one convention to the other."""
        if self.is_identity:
            return np.asarray(x, dtype=float)
        return np.asarray(self.sign) * np.asarray(x, dtype=float)

    def describe(self) -> dict[str, list[float]]:
        """Plain data for records."""
        return {"sign": list(self.sign), "offset_rad": list(self.offset)}


#: The model's own convention (docs/conventions.md).
IDENTITY = JointConvention()


def log_in_model_convention(log: JointLog, convention: JointConvention) -> JointLog:
    """A robot's joint log in the model's convention (the log itself for the identity).

    Its angles, rates, accelerations, torques and estimate are all converted.
    """
    if convention.is_identity:
        return log

    def scaled(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else convention.scale(x)

    note = (f"joint convention applied: theta = sign q + offset, sign {list(convention.sign)}, "
            f"offset {list(convention.offset)} rad")
    return dataclasses.replace(log, theta=convention.to_model(log.theta), tau=scaled(log.tau),
                               theta_dot=scaled(log.theta_dot),
                               theta_ddot=scaled(log.theta_ddot),
                               zeta_hat=scaled(log.zeta_hat), notes=(*log.notes, note))
