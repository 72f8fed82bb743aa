"""PD plus a disturbance estimate through a gain (Fig. 3, Section 5), for any estimator.

tau = tau_PD - k zeta_hat. zeta_hat estimates zeta in I theta_ddot = tau + zeta, so
cancelling it takes the minus sign (docs/reading-the-paper.md, errata "control law"); the
printed tau_PD + k zeta_hat is kept as ``compensation_sign="as_printed"``. k is the
adaptive gain of Eq. (18), or 1.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ..observers.adaptive_gain import AdaptiveGain
from ..observers.super_twisting import ObserverGains, SuperTwistingObserver
from .base import Controller, PDGains, gains_dict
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
        self._period = 0.0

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
