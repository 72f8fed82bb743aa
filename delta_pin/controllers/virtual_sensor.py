"""The paper's controller: PD minus k zeta_hat from the super-twisting observer (Fig. 3).

Its parameters are the compensated PD's (Section 5) and the observer's of Eqs. (5)-(6)
(Section 6 values); :class:`VirtualSensorController` runs the compensated PD's update on the
:class:`~delta_pin.observers.SuperTwistingObserver`, computed joint by joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..declarations import declared
from ..observers.adaptive_gain import AdaptiveGain
from ..observers.super_twisting import ObserverGains, SuperTwistingObserver
from .base import Controller, DirtyDerivative, declares_native
from .compensated import CompensatedPD, CompensationParameters
from .context import ControllerContext
from .pd import PDGains
from .registry import ControllerKind, register_kind


@dataclass(frozen=True)
class VirtualSensorParameters(CompensationParameters):
    """The paper's virtual sensor: the super-twisting observer of Eqs. (5)-(6), (16)."""

    lambda1: float = declared(ObserverGains, "lambda1")
    lambda2: float = declared(ObserverGains, "lambda2")
    rho: float = declared(ObserverGains, "rho")
    z2_form: str = declared(ObserverGains, "z2_form")
    x1_hat0: float = declared(ObserverGains, "x1_hat0")

    def observer_gains(self) -> ObserverGains:
        """The observer's gains and start."""
        return ObserverGains(lambda1=self.lambda1, lambda2=self.lambda2, rho=self.rho,
                             z2_form=self.z2_form, x1_hat0=self.x1_hat0)


class VirtualSensorController(CompensatedPD):
    """The paper's controller: PD minus k zeta_hat from the super-twisting observer.

    Its update is :meth:`CompensatedPD.update` on the
    :class:`~delta_pin.observers.super_twisting.SuperTwistingObserver`, computed joint by
    joint in Python floats: on three joints a numpy operation costs ten times the arithmetic
    it does, and the generic update's thirty of them were a third of a sample's time
    (docs/history/speed.md). The tests hold the two updates equal to the bit.

    Args:
        known_inertia: I (3, 3) [kg m^2], the only model knowledge.
        pd: PD gains of Eq. (19).
        observer: super-twisting gains, z2 form and start.
        adaptive: the gain of Eq. (18); ``AdaptiveGain(enabled=False)`` gives k = 1.
        compensation_sign: ``corrected`` (default) or ``as_printed``.

    """

    name = "virtual_sensor"

    def native_parameters(self) -> dict[str, object] | None:
        # This update is CompensatedPD's on the observer, computed joint by joint.
        return self.native_fields() if declares_native(self, VirtualSensorController) else None

    def __init__(self, known_inertia: np.ndarray, pd: PDGains | None = None,
                 observer: ObserverGains | None = None, adaptive: AdaptiveGain | None = None,
                 compensation_sign: str = "corrected") -> None:
        super().__init__(SuperTwistingObserver(known_inertia, observer), pd, adaptive,
                         compensation_sign, name="virtual_sensor")

    def reset(self, sample_period: float) -> None:
        super().reset(sample_period)
        est, gains, adaptive = self.estimator, self.pd.gains, self.adaptive
        n = len(est.inertia)
        # The constants of one sample, per joint, read once from the parts that own them.
        derivative = DirtyDerivative(gains.n, sample_period, gains.discretisation)
        self._derivative = (derivative._a, derivative._b)
        self._pd = (np.broadcast_to(gains.kp, (n,)).tolist(),
                    np.broadcast_to(gains.kd, (n,)).tolist())
        self._slope = ((1.0 - adaptive.kt) / adaptive.e_max if adaptive.enabled else None)
        self._last: list[float] | None = None  # the derivative filter's last error and rate
        self._rate = [0.0] * n

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        est, g = self.estimator, self.estimator.gains
        lambda1, lambda2, standard = g.lambda1, g.lambda2, g.z2_form == "standard"
        fa, fb = self._derivative
        kp, kd = self._pd
        slope, kt, sign, period = self._slope, self.adaptive.kt, self.sign, self._period
        measured, reference = theta.tolist(), theta_d.tolist()
        last = self._last if self._last is not None else [
            d - m for d, m in zip(reference, measured, strict=True)]  # no derivative kick
        x1_hat, x2_hat, rate = est._x1, est._x2, self._rate
        z1, z2, zeta, gain, tau, errors, x1_next, x2_next = [], [], [], [], [], [], [], []
        for i, inertia in enumerate(est._inertia):
            th, x1, x2 = measured[i], x1_hat[i], x2_hat[i]
            err = th - x1  # x1_tilde = x1 - x1_hat
            root = math.copysign(math.sqrt(abs(err)), err)  # 0 at 0, NaN at NaN
            z1_i = lambda1 * root  # Eq. (6), z1
            if standard:  # Eq. (6) corrected (docs/reading-the-paper.md)
                z2_i = lambda2 * (1.0 if err > 0 else -1.0 if err < 0 else err)
            else:
                z2_i = lambda2 * root  # Eq. (6) as printed
            zeta_i = inertia * z2_i  # Eq. (16), dot restored (docs/reading-the-paper.md)
            r = reference[i] - th  # the PD's error; e = x1 - x1d = -r
            k = 1.0 if slope is None else max(1.0 - slope * abs(r), kt)  # Eq. (18): |e| = |r|
            rate_i = fa * rate[i] + fb * (r - last[i])  # the filtered derivative of Eq. (19)
            tau_i = (kp[i] * r + kd[i] * rate_i) + sign * k * zeta_i  # Eq. (19), Section 5
            x2_next.append(x2 + period * (tau_i / inertia + z2_i))  # Eq. (5)
            x1_next.append(x1 + period * (x2 + z1_i))  # Eq. (5)
            z1.append(z1_i)
            z2.append(z2_i)
            zeta.append(zeta_i)
            gain.append(k)
            tau.append(tau_i)
            errors.append(r)
            rate[i] = rate_i
        self._last = errors
        est._z1, est._z2, est._x1, est._x2 = z1, z2, x1_next, x2_next
        self.telemetry = {"zeta_hat": np.array(zeta), "gain": np.array(gain),
                          "x1_hat": np.array(x1_hat), "x2_hat": np.array(x2_hat)}
        return np.array(tau)


def _build(context: ControllerContext, p: VirtualSensorParameters) -> Controller:
    return VirtualSensorController(context.known_inertia, pd=p, observer=p.observer_gains(),
                                   adaptive=p.adaptive_gain(),
                                   compensation_sign=p.compensation_sign)


register_kind(ControllerKind("virtual_sensor", "the paper's virtual sensor: PD minus k "
                             "zeta_hat from the super-twisting observer",
                             VirtualSensorParameters, _build,
                             ("kp", "kd", "lambda1", "lambda2", "kt")))
