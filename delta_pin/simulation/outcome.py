"""What one control period of a plant returns, whichever plant or scheme ran it."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PeriodOutcome(NamedTuple):
    """What one control period of the plant returns.

    A named tuple: immutable, and built in a fraction of a frozen dataclass's time (once a
    sample).

    Attributes:
        q, v: the state at the end of the period, on the closures.
        a_start: tree accelerations at the start (the sample's true theta_ddot).
        residual_before: the closure residual the period reports [m]: for the RK4 scheme
            the largest found before a projection (the integrator's drift); for the
            multirate scheme that of the assembled end state; for MuJoCo its violation.
        rcond: reciprocal 1-norm condition number of the passive block (NaN where not
            computed). The kernel's plant reports the exact number wherever it lies below
            the guard's bound ``1 / SINGULARITY_CONDITION_BOUND``; above it, a certified
            lower bound (within a factor of three of the number) may stand in, so the
            guard decides as on the exact number.
        platform: platform point at the end of the period [m].

    """

    q: np.ndarray
    v: np.ndarray
    a_start: np.ndarray
    residual_before: float
    rcond: float
    platform: np.ndarray
