"""Joint-space references: a robot's recorded joint path, and a serial arm's sinusoid."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..exceptions import DeltaPinError, ParameterError, TrajectoryError
from ..robot.kinematics import DeltaGeometry
from .base import JointReference, Trajectory


@dataclass(frozen=True, eq=False)
class JointPath(Trajectory):
    """A joint path given sample by sample (a robot's recorded or planned motion).

    The angles, rates and accelerations are the model's (a robot's own convention already
    applied, :class:`~delta_pin.robot.robot_file.JointConvention`). At the path's own sample
    times the reference is the samples themselves; between them, the angle is the cubic
    Hermite interpolant through the angles and rates, and the rate the one through the
    rates and accelerations (whose derivative is the acceleration). Before the first
    sample and after the last the robot rests there. A run on it starts at its first
    sample, at rest.

    Attributes:
        t: sample times [s], increasing.
        theta, theta_dot, theta_ddot: (n, 3) [rad, rad/s, rad/s^2].
        name: the path's name in records.
        source: where it came from (a file).

    """

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    name: str = "joint_path"
    source: str = ""
    _splines: list = field(default_factory=list, init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).ravel()
        arrays = [np.asarray(getattr(self, k), dtype=float)
                  for k in ("theta", "theta_dot", "theta_ddot")]
        if len(t) < 2 or any(a.shape != (len(t), 3) for a in arrays):
            raise ParameterError("joint path", f"{len(t)} times", "at least two samples of "
                                 "three angles, rates and accelerations")
        if not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise ParameterError(f"t[{k}]", float(t[k]), "times that increase")
        if not all(np.all(np.isfinite(a)) for a in [t, *arrays]):
            raise ParameterError("joint path", self.source or self.name, "finite values")
        for name, value in zip(("t", "theta", "theta_dot", "theta_ddot"), [t, *arrays],
                               strict=True):
            object.__setattr__(self, name, value)

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "source": self.source, "samples": len(self.t),
                "duration_s": float(self.t[-1] - self.t[0])}

    def initial_theta(self, geometry: DeltaGeometry) -> np.ndarray:
        return self.theta[0].copy()

    def _sampled(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at ``t``: the samples where they fall on the path's own times."""
        tc = np.clip(t, self.t[0], self.t[-1])
        index = np.searchsorted(self.t, tc)
        index = np.clip(index, 0, len(self.t) - 1)
        exact = np.isclose(self.t[index], tc, rtol=0.0, atol=1e-12)
        if np.all(exact):
            theta, rate, accel = (a[index].copy() for a in (self.theta, self.theta_dot,
                                                            self.theta_ddot))
        else:
            if not self._splines:
                self._splines.extend([CubicHermiteSpline(self.t, self.theta, self.theta_dot),
                                      CubicHermiteSpline(self.t, self.theta_dot,
                                                         self.theta_ddot)])
            angle, speed = self._splines
            theta, rate, accel = angle(tc), speed(tc), speed(tc, 1)
        outside = (t < self.t[0]) | (t > self.t[-1])
        rate[outside], accel[outside] = 0.0, 0.0
        return theta, rate, accel

    def reference(self, geometry: DeltaGeometry, t: np.ndarray) -> JointReference:
        t = np.asarray(t, dtype=float)
        theta, theta_dot, theta_ddot = self._sampled(t)
        n = len(t)
        pos, vel, acc = (np.empty((n, 3)) for _ in range(3))
        for k in range(n):
            try:
                pos[k] = geometry.forward_kinematics(theta[k])
                jac = geometry.jacobian(theta[k], pos[k])
                vel[k] = jac @ theta_dot[k]
                acc[k] = jac @ theta_ddot[k] + geometry.jacobian_drift(theta[k], theta_dot[k],
                                                                       pos[k])
            except DeltaPinError as exc:
                raise TrajectoryError(float(t[k]), f"theta = {theta[k]} rad: {exc}") from exc
        return JointReference(t, pos, vel, acc, theta, theta_dot, theta_ddot)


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
