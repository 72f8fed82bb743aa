"""Cartesian reference trajectories and their exact mapping to joint references.

A trajectory gives the platform position, velocity and acceleration analytically; the joint
references follow through the model's kinematics, not by finite differences of IK:
theta_d = IK(p), theta_dot_d = J^-1 p_dot, theta_ddot_d = J^-1 (p_ddot - J_dot theta_dot_d).
Add a trajectory by subclassing :class:`CartesianTrajectory`.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .exceptions import DeltaPinError, ParameterError, TrajectoryError
from .kinematics import DeltaGeometry


class CartesianTrajectory(ABC):
    """A platform path p(t) with analytic derivatives; all in m, m/s, m/s^2."""

    name: str = "trajectory"

    @abstractmethod
    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at times ``t`` (n,), each (n, 3)."""

    def describe(self) -> dict[str, object]:
        """Parameters for records."""
        return {"name": self.name}

    def bind(self, geometry: DeltaGeometry) -> CartesianTrajectory:
        """This trajectory with anything left to the robot (a default centre) filled in."""
        return self


@dataclass(frozen=True)
class Circle(CartesianTrajectory):
    """Horizontal circle p = c + r (cos w t, sin w t, 0), w = 2 pi / period.

    The default is the reading of the paper's unstated reference (reading-the-paper.md):
    radius 50 mm about the z axis at the theta = 0 height, period 2 s, from (r, 0) at t = 0.

    Attributes:
        radius: r [m].
        period: [s].
        centre: c [m]; None puts it on the z axis at the theta = 0 platform height.

    """

    radius: float = 0.05
    period: float = 2.0
    centre: tuple[float, float, float] | None = None
    name: str = "circle"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ParameterError("radius", self.radius, "a positive radius in m")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ParameterError("period", self.period, "a positive period in s")

    def bind(self, geometry: DeltaGeometry) -> Circle:
        if self.centre is not None:
            return self
        z0 = float(geometry.forward_kinematics(np.zeros(3))[2])
        return dataclasses.replace(self, centre=(0.0, 0.0, z0))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.centre is None:
            raise ParameterError("centre", None, "a centre; call bind(geometry) first")
        w = 2 * math.pi / self.period
        t = np.asarray(t, dtype=float)
        c, s = np.cos(w * t), np.sin(w * t)
        z = np.zeros_like(t)
        r = self.radius
        pos = np.column_stack([r * c, r * s, z]) + np.array(self.centre)
        vel = np.column_stack([-r * w * s, r * w * c, z])
        acc = np.column_stack([-r * w * w * c, -r * w * w * s, z])
        return pos, vel, acc

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "radius_m": self.radius, "period_s": self.period,
                "centre_m": None if self.centre is None else list(self.centre)}


@dataclass(frozen=True)
class JointReference:
    """Joint references on a time grid, with the Cartesian path they came from.

    Attributes:
        t: times (n,) [s].
        p, p_dot, p_ddot: platform reference (n, 3) [m, m/s, m/s^2].
        theta, theta_dot, theta_ddot: joint reference (n, 3) [rad, rad/s, rad/s^2].

    """

    t: np.ndarray
    p: np.ndarray
    p_dot: np.ndarray
    p_ddot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray


def joint_reference(trajectory: CartesianTrajectory, geometry: DeltaGeometry,
                    t: np.ndarray) -> JointReference:
    """Map ``trajectory`` to joint references at times ``t`` through ``geometry``.

    Raises:
        TrajectoryError: naming the first time at which the path is unreachable or
            singular; nothing is run before every sample has been checked.

    """
    pos, vel, acc = trajectory.bind(geometry).evaluate(t)
    n = len(t)
    theta = np.empty((n, 3))
    theta_dot = np.empty((n, 3))
    theta_ddot = np.empty((n, 3))
    for k in range(n):
        try:
            th = geometry.inverse_kinematics(pos[k])
            jac = geometry.jacobian(th, pos[k])
            td = np.linalg.solve(jac, vel[k])
            drift = geometry.jacobian_drift(th, td, pos[k])
        except DeltaPinError as exc:
            raise TrajectoryError(float(t[k]), f"p = {pos[k]} m: {exc}") from exc
        theta[k], theta_dot[k] = th, td
        theta_ddot[k] = np.linalg.solve(jac, acc[k] - drift)
    return JointReference(np.asarray(t, dtype=float), pos, vel, acc, theta, theta_dot,
                          theta_ddot)


def joint_sinusoid(t: np.ndarray, home: np.ndarray, amplitude: float, period: float,
                   end_effector: object) -> JointReference:
    """theta_d = home + A sin(2 pi t / P + phi_i), phi_i = i pi / n, for a serial arm.

    ``end_effector(theta)`` gives the end-effector position [m] for the Cartesian part
    (its velocity and acceleration are left NaN: the arm is driven in joint space).
    """
    home = np.asarray(home, dtype=float)
    n = len(home)
    w = 2 * math.pi / period
    phase = np.arange(n) * math.pi / n
    arg = np.outer(t, np.full(n, w)) + phase
    theta = home + amplitude * np.sin(arg)
    theta_dot = amplitude * w * np.cos(arg)
    theta_ddot = -amplitude * w * w * np.sin(arg)
    p = np.array([end_effector(th) for th in theta])
    nan = np.full_like(p, np.nan)
    return JointReference(np.asarray(t, dtype=float), p, nan, nan, theta, theta_dot, theta_ddot)
