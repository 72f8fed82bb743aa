"""PD plus a disturbance estimate through a gain (Fig. 3, Section 5), for any estimator.

tau = tau_PD - k zeta_hat. zeta_hat estimates zeta in I theta_ddot = tau + zeta, so
cancelling it takes the minus sign (docs/reading-the-paper.md, errata "control law"); the
printed tau_PD + k zeta_hat is kept as ``compensation_sign="as_printed"``. k is the
adaptive gain of Eq. (18), or 1.

Each built-in estimator is a controller kind of its own name
(:mod:`delta_pin.controllers.estimator_kinds`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..declarations import declared, param
from ..exceptions import ParameterError
from ..observers.adaptive_gain import AdaptiveGain
from ..observers.base import Estimator, check_estimator
from .base import Controller, declares_native, gains_dict
from .pd import PDGains, PDLaw

COMPENSATION_SIGNS = ("corrected", "as_printed")


@dataclass(frozen=True)
class CompensationParameters(PDGains):
    """A PD minus k times an estimate of zeta (Section 5): the PD's gains and the gain k."""

    adaptive: bool = declared(AdaptiveGain, "enabled")
    kt: float = declared(AdaptiveGain, "kt")
    e_max: float = declared(AdaptiveGain, "e_max")
    compensation_sign: str = param("corrected", "-", COMPENSATION_SIGNS,
                                   "tau = tau_PD - k zeta_hat (corrected) or + (as printed)")

    def adaptive_gain(self) -> AdaptiveGain:
        """The gain of Eq. (18), or k = 1."""
        return AdaptiveGain(kt=self.kt, e_max=self.e_max, enabled=self.adaptive)


class CompensatedPD(Controller):
    """PD of Eq. (19) minus k times an estimator's zeta_hat.

    Args:
        estimator: a :class:`~delta_pin.observers.Estimator`.
        pd: PD gains of Eq. (19).
        adaptive: the gain of Eq. (18); ``AdaptiveGain(enabled=False)`` gives k = 1.
        compensation_sign: ``corrected`` (default) or ``as_printed``.
        name: the controller's name in records.

    Raises:
        ParameterError: for an estimator that does not meet the contract, or an unknown
            compensation sign.

    """

    def __init__(self, estimator: Estimator, pd: PDGains | None = None,
                 adaptive: AdaptiveGain | None = None, compensation_sign: str = "corrected",
                 name: str | None = None) -> None:
        super().__init__()
        check_estimator(estimator)
        if compensation_sign not in COMPENSATION_SIGNS:
            raise ParameterError("compensation_sign", compensation_sign,
                                 f"one of {COMPENSATION_SIGNS}")
        self.pd = PDLaw((pd or PDGains()).pd_gains())
        self.estimator = estimator
        self.adaptive = adaptive or AdaptiveGain()
        self.sign = -1.0 if compensation_sign == "corrected" else 1.0
        self.compensation_sign = compensation_sign
        self.name = name or f"pd_{estimator.name}"

    def reset(self, sample_period: float) -> None:
        self.pd.reset(sample_period)
        self.estimator.reset(sample_period)
        self._period = sample_period

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        est = self.estimator
        before = est.observed_state()
        zeta_hat = est.estimate(theta)  # Eq. (16) for the virtual sensor
        k = self.adaptive(theta - theta_d)  # Eq. (18), e = x1 - x1d
        tau = self.pd(theta, theta_d) + self.sign * k * zeta_hat  # Section 5 (errata: sign)
        est.propagate(tau)  # Eq. (5) for the virtual sensor
        self.telemetry = {"zeta_hat": zeta_hat, "gain": k, **before}
        return tau

    def native_parameters(self) -> dict[str, object] | None:
        """PD, gain and sign, with the estimator's C form (None if it has none)."""
        return self.native_fields() if declares_native(self, CompensatedPD) else None

    def native_fields(self) -> dict[str, object] | None:
        """The C form of this update: the PD, the gain, the sign and the estimator's."""
        estimator = self.estimator.native_parameters()
        if estimator is None:
            return None
        a = self.adaptive
        return {**self.pd.native_parameters(), **estimator, "sign": self.sign,
                "adaptive": int(a.enabled), "kt": a.kt, "e_max": a.e_max,
                "inertia": np.asarray(self.estimator.inertia).tolist()}

    def describe(self) -> dict[str, object]:
        info = self.estimator.describe()
        return {"name": self.name, "pd": gains_dict(self.pd.gains), "estimator": info,
                "observer": info.get("gains"), "adaptive_gain": gains_dict(self.adaptive),
                "compensation_sign": self.compensation_sign,
                "known_inertia_kg_m2": np.asarray(self.estimator.inertia).tolist()}
