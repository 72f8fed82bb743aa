"""PD plus a disturbance estimate through a gain (Fig. 3, Section 5), for any estimator.

tau = tau_PD - k zeta_hat. zeta_hat estimates zeta in I theta_ddot = tau + zeta, so
cancelling it takes the minus sign (docs/reading-the-paper.md, errata "control law"); the
printed tau_PD + k zeta_hat is kept as ``compensation_sign="as_printed"``. k is the
adaptive gain of Eq. (18), or 1.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ParameterError
from ..observers.adaptive_gain import AdaptiveGain
from ..observers.super_twisting import ObserverGains, SuperTwistingObserver
from .base import Controller, DirtyDerivative, PDGains, gains_dict
from .pd import PDLaw

COMPENSATION_SIGNS = ("corrected", "as_printed")


class CompensatedPD(Controller):
    """PD of Eq. (19) minus k times an estimator's zeta_hat.

    Args:
        estimator: anything with ``reset()``, ``estimate(theta) -> zeta_hat`` and
            ``propagate(tau, period)`` (see :mod:`delta_pin.observers.estimators`).
        pd: PD gains of Eq. (19).
        adaptive: the gain of Eq. (18); ``AdaptiveGain(enabled=False)`` gives k = 1.
        compensation_sign: ``corrected`` (default) or ``as_printed``.
        name: the controller's name in records.

    """

    def __init__(self, estimator: object, pd: PDGains | None = None,
                 adaptive: AdaptiveGain | None = None, compensation_sign: str = "corrected",
                 name: str | None = None) -> None:
        super().__init__()
        if compensation_sign not in COMPENSATION_SIGNS:
            raise ParameterError("compensation_sign", compensation_sign,
                                 f"one of {COMPENSATION_SIGNS}")
        self.pd = PDLaw(pd or PDGains())
        self.estimator = estimator
        self.adaptive = adaptive or AdaptiveGain()
        self.sign = -1.0 if compensation_sign == "corrected" else 1.0
        self.compensation_sign = compensation_sign
        self.name = name or f"pd_{getattr(estimator, 'name', 'estimator')}"

    def reset(self, sample_period: float) -> None:
        self.pd.reset(sample_period)
        self.estimator.reset()
        self._period = sample_period

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        est = self.estimator
        before = {}
        for key in ("x1_hat", "x2_hat"):
            value = getattr(est, key, None)
            if value is not None:
                before[key] = value.copy()
        zeta_hat = est.estimate(theta)  # Eq. (16) for the virtual sensor
        k = self.adaptive(theta - theta_d)  # Eq. (18), e = x1 - x1d
        tau = self.pd(theta, theta_d) + self.sign * k * zeta_hat  # Section 5 (errata: sign)
        est.propagate(tau, self._period)  # Eq. (5) for the virtual sensor
        self.telemetry = {"zeta_hat": zeta_hat, "gain": k, **before}
        return tau

    def describe(self) -> dict[str, object]:
        est = self.estimator
        info: dict[str, object] = {"name": getattr(est, "name", type(est).__name__)}
        for attr in ("gains", "tuning"):
            if hasattr(est, attr):
                info[attr] = gains_dict(getattr(est, attr))
        return {"name": self.name, "pd": gains_dict(self.pd.gains), "estimator": info,
                "observer": info.get("gains"), "adaptive_gain": gains_dict(self.adaptive),
                "compensation_sign": self.compensation_sign,
                "known_inertia_kg_m2": np.asarray(est.inertia).tolist()}


class VirtualSensorController(CompensatedPD):
    """The paper's controller: PD minus k zeta_hat from the super-twisting observer.

    Its update is :meth:`CompensatedPD.update` on the
    :class:`~delta_pin.observers.super_twisting.SuperTwistingObserver`, computed joint by
    joint in Python floats: on three joints a numpy operation costs ten times the arithmetic
    it does, and the generic update's thirty of them were a third of a sample's time
    (README, "Speed"). The tests hold the two updates equal to the bit.

    Args:
        known_inertia: I (3, 3) [kg m^2], the only model knowledge.
        pd: PD gains of Eq. (19).
        observer: super-twisting gains, z2 form and start.
        adaptive: the gain of Eq. (18); ``AdaptiveGain(enabled=False)`` gives k = 1.
        compensation_sign: ``corrected`` (default) or ``as_printed``.

    """

    name = "virtual_sensor"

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
