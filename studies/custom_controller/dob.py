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

from delta_pin.controllers import CompensatedPD, PDGains, param
from delta_pin.observers import AdaptiveGain, Estimator


class DisturbanceObserver(Estimator):
    """zeta_hat = Q(s)(I s^2 theta - tau) with Q(s) = w^2 / (s + w)^2, per joint.

    An :class:`~delta_pin.observers.Estimator`: the run calls :meth:`reset` with its sample
    period (the filters are discretised there, so a reused observer never keeps another
    period's matrices), then :meth:`estimate` and :meth:`propagate` at every sample.
    """

    name = "dob"

    def __init__(self, known_inertia: np.ndarray, bandwidth: float) -> None:
        super().__init__(known_inertia)  # I as one value per joint, checked
        self.bandwidth = bandwidth

    def reset(self, sample_period: float) -> None:
        self.start(sample_period)  # checks and keeps T
        w = self.bandwidth
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
        big = np.zeros((3, 3))
        big[:2, :2], big[:2, 2] = a * sample_period, np.array([0.0, w * w]) * sample_period
        m = expm(big)
        self._phi, self._gamma = m[:2, :2], m[:2, 2]
        self._angle = None  # filter of theta: (x, x') per joint
        self._torque = np.zeros((2, len(self.inertia)))
        self._theta = None

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        if self._angle is None:  # start at rest on the first measurement
            self._angle = np.vstack([theta, np.zeros_like(theta)])
        self._theta = theta.copy()
        w = self.bandwidth
        x, v = self._angle
        accel = w * w * (theta - x) - 2.0 * w * v  # s^2 Q(s) theta at this sample
        return self.inertia * accel - self._torque[0]

    def propagate(self, tau: np.ndarray) -> None:
        self._angle = self._phi @ self._angle + np.outer(self._gamma, self._theta)
        self._torque = self._phi @ self._torque + np.outer(self._gamma, tau)


@dataclass(frozen=True)
class DOBParameters(PDGains):
    """What a study may set: the PD's gains (declared by PDGains) and the Q filter's."""

    bandwidth: float = param(200.0, "rad/s", (1.0, 5000.0), "the Q filter's bandwidth w", "log",
                             (20.0, 2000.0))


def make(context, bandwidth: float, **pd: object):
    """The controller for one run: ``context`` says what it may know (ControllerContext)."""
    observer = DisturbanceObserver(context.known_inertia, bandwidth)
    return CompensatedPD(observer, pd=PDGains(**pd), adaptive=AdaptiveGain(enabled=False),
                         name="dob")


make.parameters = DOBParameters
