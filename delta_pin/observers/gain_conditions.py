"""Gain conditions of the super-twisting observer: the paper's and the literature's.

For the observer error x1~' = x2~ - l1 |x1~|^(1/2) sign(x1~), x2~' = zeta_bar - l2 sign(x1~)
with |zeta_bar| <= rho (Eq. (8)), each condition says which (l1, l2) are guaranteed to
converge:

``paper_eq15``
    Eq. (15): l1 > 0 and l2 > (rho l1^2 + 2 rho^2) / l1^2.
``levant_1998``
    Levant, "Robust exact differentiation via sliding mode technique", Automatica 34(3),
    1998: l2 > rho and l1^2 >= 4 rho (l2 + rho) / (l2 - rho).
``davila_2005``
    Davila, Fridman and Levant, "Second-order sliding-mode observer for mechanical
    systems", IEEE TAC 50(11), 2005: l2 > rho and l1 > sqrt(2 / (l2 - rho)) (l2 + rho)
    (1 + p) / (1 - p) for some p in (0, 1); the bound used is its infimum, p -> 0.

Levant's recommended setting l1 = 1.5 sqrt(rho), l2 = 1.1 rho (Int. J. Control 76(9/10),
2003), proved stable by Seeber and Horn (Automatica 84, 2017), is offered as a design, not
as a condition.

These conditions are for the standard form z2 = l2 sign(x1~); the paper applies Eq. (15)
to its printed form too, and so does the report, saying so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError


def paper_eq15(l1: float, l2: float, rho: float) -> bool:
    """Eq. (15)."""
    return l1 > 0 and l2 > (rho * l1**2 + 2 * rho**2) / l1**2


def levant_1998(l1: float, l2: float, rho: float) -> bool:
    """Levant (1998), the robust exact differentiator's sufficient condition."""
    return l2 > rho and l1**2 >= 4 * rho * (l2 + rho) / (l2 - rho)


def davila_2005(l1: float, l2: float, rho: float) -> bool:
    """Davila, Fridman and Levant (2005), with p -> 0."""
    return l2 > rho and l1 > math.sqrt(2.0 / (l2 - rho)) * (l2 + rho)


CONDITIONS: dict[str, tuple[Callable[[float, float, float], bool], str]] = {
    "paper_eq15": (paper_eq15, "Eq. (15) of the paper"),
    "levant_1998": (levant_1998, "Levant, Automatica 34(3), 1998"),
    "davila_2005": (davila_2005, "Davila, Fridman and Levant, IEEE TAC 50(11), 2005 (p -> 0)"),
}


def levant_2003_setting(rho: float) -> tuple[float, float]:
    """(l1, l2) = (1.5 sqrt(rho), 1.1 rho): Levant 2003, proved by Seeber and Horn 2017."""
    if not (math.isfinite(rho) and rho > 0):
        raise ParameterError("rho", rho, "a positive finite bound [rad/s^2]")
    return 1.5 * math.sqrt(rho), 1.1 * rho


def _bisect(ok: Callable[[float], bool], lo: float, hi: float) -> float:
    """Largest x in [lo, hi] with ok(x), for ok true below some threshold, false above."""
    if not ok(lo):
        return lo
    if ok(hi):
        return hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def rho_max(condition: str, l1: float, l2: float) -> float:
    """The largest disturbance bound rho [rad/s^2] for which ``condition`` holds."""
    check = CONDITIONS[condition][0]
    return _bisect(lambda r: check(l1, l2, r), 0.0, max(l2, 1e-12))


def _smallest(ok: Callable[[float], bool], scale: float) -> float | None:
    """Smallest x > 0 with ok(x).

    A log-spaced scan (conditions need not be monotone, e.g. Davila's in l2), then
    bisection between the last failure and the first success.
    """
    grid = scale * np.logspace(-6, 8, 1401)
    passing = np.flatnonzero([ok(float(x)) for x in grid])
    if len(passing) == 0:
        return None
    k = int(passing[0])
    if k == 0:
        return float(grid[0])
    lo, hi = float(grid[k - 1]), float(grid[k])
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def min_lambda2(condition: str, l1: float, rho: float) -> float | None:
    """The smallest l2 meeting ``condition`` for the given l1 and rho (None if none)."""
    check = CONDITIONS[condition][0]
    return _smallest(lambda x: check(l1, x, rho), max(rho, 1e-12))


def min_lambda1(condition: str, l2: float, rho: float) -> float | None:
    """The smallest l1 meeting ``condition`` for the given l2 and rho (None if none)."""
    check = CONDITIONS[condition][0]
    return _smallest(lambda x: check(x, l2, rho), max(math.sqrt(rho), 1e-12))


@dataclass(frozen=True)
class GainAssessment:
    """One condition against a gain pair and a disturbance bound."""

    condition: str
    source: str
    holds: bool
    rho_max: float
    margin: float
    min_lambda2_for_lambda1: float | None
    min_lambda1_for_lambda2: float | None


def assess_gains(l1: float, l2: float, rho: float) -> list[GainAssessment]:
    """Every condition for (l1, l2) at disturbance bound ``rho`` [rad/s^2].

    ``margin`` is rho_max / rho: above 1 the pair tolerates that many times the bound.
    """
    for name, value in (("lambda1", l1), ("lambda2", l2), ("rho", rho)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(name, value, "a positive finite number")
    out = []
    for name, (check, source) in CONDITIONS.items():
        rm = rho_max(name, l1, l2)
        out.append(GainAssessment(name, source, check(l1, l2, rho), rm, rm / rho,
                                  min_lambda2(name, l1, rho), min_lambda1(name, l2, rho)))
    return out
