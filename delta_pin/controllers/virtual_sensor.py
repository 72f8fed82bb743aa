"""PD plus the virtual sensor's estimate through the adaptive gain (Fig. 3, Section 5)."""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ..observers.adaptive_gain import AdaptiveGain
from ..observers.super_twisting import ObserverGains, SuperTwistingObserver
from .base import Controller, PDGains, gains_dict
from .pd import PDLaw

COMPENSATION_SIGNS = ("corrected", "as_printed")


class VirtualSensorController(Controller):
    """tau = tau_PD - k zeta_hat, zeta_hat from the super-twisting observer (Eqs. (5)-(19)).

    zeta_hat estimates zeta in I theta_ddot = tau + zeta, so cancelling it takes
    tau_PD - k zeta_hat (reading-the-paper.md, errata "control law"); the printed
    tau_PD + k zeta_hat is kept as ``compensation_sign="as_printed"``.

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
        super().__init__()
        if compensation_sign not in COMPENSATION_SIGNS:
            raise ParameterError("compensation_sign", compensation_sign,
                                 f"one of {COMPENSATION_SIGNS}")
        self.pd = PDLaw(pd or PDGains())
        self.observer = SuperTwistingObserver(known_inertia, observer)
        self.adaptive = adaptive or AdaptiveGain()
        self.sign = -1.0 if compensation_sign == "corrected" else 1.0
        self.compensation_sign = compensation_sign
        self._period = 0.0

    def reset(self, sample_period: float) -> None:
        self.pd.reset(sample_period)
        self.observer.reset()
        self._period = sample_period

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        obs = self.observer
        x1_hat, x2_hat = obs.x1_hat.copy(), obs.x2_hat.copy()
        zeta_hat = obs.estimate(theta)  # Eq. (16)
        k = self.adaptive(theta - theta_d)  # Eq. (18), e = x1 - x1d
        tau = self.pd(theta, theta_d) + self.sign * k * zeta_hat  # Section 5 (errata: sign)
        obs.propagate(tau, self._period)  # Eq. (5)
        self.telemetry = {"zeta_hat": zeta_hat, "x1_hat": x1_hat, "x2_hat": x2_hat, "gain": k}
        return tau

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "pd": gains_dict(self.pd.gains),
                "observer": gains_dict(self.observer.gains),
                "adaptive_gain": gains_dict(self.adaptive),
                "compensation_sign": self.compensation_sign,
                "known_inertia_kg_m2": self.observer.inertia.tolist()}
