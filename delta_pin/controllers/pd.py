"""The paper's PD controller, Eq. (19), on the joint error."""

from __future__ import annotations

import numpy as np

from .base import Controller, DirtyDerivative, PDGains, gains_dict


class PDLaw:
    """tau_PD = k_p r + k_d D(r), r = theta_d - theta, D the filtered derivative (Eq. (19))."""

    def __init__(self, gains: PDGains) -> None:
        self.gains = gains
        self._kp, self._kd = np.asarray(gains.kp), np.asarray(gains.kd)  # PDGains holds floats
        self._derivative: DirtyDerivative  # set by reset()

    def reset(self, sample_period: float) -> None:
        """Clear the derivative filter for a run sampled every ``sample_period`` [s]."""
        g = self.gains
        self._derivative = DirtyDerivative(g.n, sample_period, g.discretisation)

    def __call__(self, theta: np.ndarray, theta_d: np.ndarray) -> np.ndarray:
        r = theta_d - theta
        return self._kp * r + self._kd * self._derivative.update(r)  # Eq. (19)


class PDController(Controller):
    """PD only: the paper's baseline without disturbance compensation (Fig. 6)."""

    name = "pd_only"

    def __init__(self, gains: PDGains | None = None) -> None:
        super().__init__()
        self.pd = PDLaw(gains or PDGains())

    def reset(self, sample_period: float) -> None:
        self.pd.reset(sample_period)

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        return self.pd(theta, theta_d)

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "pd": gains_dict(self.pd.gains)}
