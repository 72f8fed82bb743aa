"""The adaptive compensation gain of Eq. (18)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..declarations import param
from ..exceptions import ParameterError


@dataclass(frozen=True)
class AdaptiveGain:
    """k_i = 1 - (1 - kt_i) |e_i| / e_max_i, clipped to [kt_i, 1] (Eq. (18)).

    The clipping is the default reading of docs/reading-the-paper.md ("Adaptive gain").

    Attributes:
        kt: kt_i in (0, 1) [-] (Section 6: 0.1; Fig. 9 repeats with a high value).
        e_max: the largest allowed joint error e_max_i [rad] (Section 6: 1).
        enabled: False gives k = 1 (compensation without the adaptive gain).

    """

    kt: float = param(0.1, "-", (1e-6, 0.999999), "kt of Eq. (18)", "linear",
                      (0.01, 0.99))  # Section 6
    e_max: float = param(1.0, "rad", (1e-6, 10.0), "e_max of Eq. (18)")  # Section 6
    enabled: bool = param(True, "-", (False, True), "the adaptive gain of Eq. (18) (else k = 1)")

    def __post_init__(self) -> None:
        if not (0.0 < self.kt < 1.0):
            raise ParameterError("kt", self.kt, "a number in (0, 1) (Eq. (18))")
        if not (math.isfinite(self.e_max) and self.e_max > 0.0):
            raise ParameterError("e_max", self.e_max, "a positive error bound in rad")

    def __call__(self, error: np.ndarray) -> np.ndarray:
        """K (3,) for the joint error e = theta - theta_d [rad]."""
        if not self.enabled:
            return np.ones_like(error)
        k = 1.0 - (1.0 - self.kt) / self.e_max * np.abs(error)  # Eq. (18)
        # Clipped to [kt, 1]: k <= 1 already (kt < 1, e_max > 0), so only the floor acts.
        return np.maximum(k, self.kt)
