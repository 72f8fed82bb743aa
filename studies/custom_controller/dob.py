"""A controller from outside delta-pin: PD plus a classical disturbance observer (DOB).

The DOB of Ohnishi, Shibata and Murakami (IEEE/ASME Trans. Mechatronics 1(1), 1996) knows
the same as the paper's virtual sensor, the diagonal inertia I and the measured angles:

    zeta_hat = Q(s) (I s^2 theta - tau),    Q(s) = w^2 / (s + w)^2,

a low-pass Q of relative degree two, so that Q(s) I s^2 is proper. Both filters are one
critically damped second-order low-pass per joint, x'' = w^2 (u - x) - 2 w x', sampled
exactly under a zero-order hold; s^2 Q(s) theta is that filter's x''. The estimate is
subtracted from the PD, as in the paper's Section 5.

A study names it as ``type = "dob:make"`` (this folder is on the import path of the study
file beside it); ``make.parameters`` declares its parameters, so the study checks them
and a gain axis can sweep them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from delta_pin.controllers import CompensatedPD, PDGains
from delta_pin.observers import AdaptiveGain
from delta_pin.study.kinds import param


class DisturbanceObserver:
    """zeta_hat = Q(s)(I s^2 theta - tau) with Q(s) = w^2 / (s + w)^2, per joint."""

    name = "dob"

    def __init__(self, known_inertia: np.ndarray, bandwidth: float) -> None:
        inertia = np.asarray(known_inertia, dtype=float)
        self.inertia = np.diag(inertia) if inertia.ndim == 2 else inertia
        self.bandwidth = bandwidth
        self._phi = None
        self.reset()

    def reset(self) -> None:
        self._angle = None  # filter of theta: (x, x') per joint
        self._torque = np.zeros((2, len(self.inertia)))
        self._theta = None

    def _discretise(self, period: float) -> None:
        w = self.bandwidth
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
        big = np.zeros((3, 3))
        big[:2, :2], big[:2, 2] = a * period, np.array([0.0, w * w]) * period
        m = expm(big)
        self._phi, self._gamma = m[:2, :2], m[:2, 2]

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        if self._angle is None:  # start at rest on the first measurement
            self._angle = np.vstack([theta, np.zeros_like(theta)])
        self._theta = theta.copy()
        w = self.bandwidth
        x, v = self._angle
        accel = w * w * (theta - x) - 2.0 * w * v  # s^2 Q(s) theta at this sample
        return self.inertia * accel - self._torque[0]

    def propagate(self, tau: np.ndarray, period: float) -> None:
        if self._phi is None:
            self._discretise(period)
        self._angle = self._phi @ self._angle + np.outer(self._gamma, self._theta)
        self._torque = self._phi @ self._torque + np.outer(self._gamma, tau)


@dataclass(frozen=True)
class DOBParameters:
    """What a study may set (units and ranges, checked on load)."""

    bandwidth: float = param(200.0, "rad/s", (1.0, 5000.0), "the Q filter's bandwidth w", "log")
    kp: float = param(25.0, "N m/rad", (0.0, 1e4), "the PD's k_p", "log")
    kd: float = param(1.0, "N m s/rad", (0.0, 1e3), "the PD's k_d", "log")


def make(context, bandwidth: float, kp: float, kd: float):
    """The controller for one run: ``context`` says what it may know (delta_pin.study)."""
    observer = DisturbanceObserver(context.known_inertia, bandwidth)
    return CompensatedPD(observer, pd=PDGains(kp=kp, kd=kd), adaptive=AdaptiveGain(enabled=False),
                         name="dob")


make.parameters = DOBParameters
