"""How sure a ranking is: aggregate statistics as Agarwal et al. (NeurIPS 2021) recommend.

"Deep Reinforcement Learning at the Edge of the Statistical Precipice" (the rliable
library) asks of a comparison over many tasks and few runs a task, instead of a mean and
a ranking:

- the **interquartile mean** (IQM, the mean of the middle half of all runs: robust to the
  few runs that stop or blow up, less noisy than the median), with a **stratified
  bootstrap** 95% interval (runs resampled within each task, so every task keeps its
  weight);
- **performance profiles**: for each threshold τ the share of runs whose error is at most
  τ, a whole distribution instead of one number;
- the **probability of improvement** P(X < Y) that a run of X beats one of Y on the same
  task (lower error is better), averaged over tasks, with its interval.

Here a task is a cell of the study (one sweep level: same robot, path, mismatch), its runs
its replicates. A run that stopped counts as an infinite error: it is in the worst
quarter unless a quarter of the runs stopped, when the IQM is infinite too. The bootstrap
is :func:`scipy.stats.bootstrap` with one sample per cell (its samples are resampled
independently: exactly a stratified bootstrap), percentile intervals. An interval needs
two runs in every cell; with fewer there is none (NaN), the rule the figures follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats

#: What a stratified-bootstrap interval is made of: resamples and confidence.
N_RESAMPLES = 2000
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """A statistic and its stratified-bootstrap interval (NaN bounds: too few runs)."""

    estimate: float
    low: float
    high: float

    def text(self, digits: int = 2) -> str:
        """``estimate [low, high]``, or the estimate alone when there is no interval."""
        if math.isnan(self.low):
            return f"{self.estimate:.{digits}f}"
        return f"{self.estimate:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


@dataclass(frozen=True)
class Strata:
    """Every controller's errors, cell by cell [mm]; a stopped run is ``inf``.

    Attributes:
        cells: the cells' keys (sweep kind, level index), in order.
        errors: per controller, one array per cell (its replicates).

    """

    cells: tuple[tuple[str, int], ...]
    errors: dict[str, tuple[np.ndarray, ...]]

    @classmethod
    def from_records(cls, records: list[dict], metric: str) -> Strata:
        """The strata of a study's records (``metric`` of each run's metrics)."""
        groups: dict[tuple[str, int], dict[str, list[float]]] = {}
        for r in records:
            task = r["task"]
            value = (math.inf if r["error"] is not None or r["metrics"] is None
                     else float(r["metrics"][metric]))
            groups.setdefault((task["kind"], int(task["level_index"])), {}).setdefault(
                task["controller"], []).append(value)
        keys = tuple(sorted(groups))
        controllers = sorted({c for by in groups.values() for c in by})
        errors = {c: tuple(np.asarray(groups[k].get(c, []), dtype=float) for k in keys)
                  for c in controllers}
        return cls(keys, errors)

    def runs(self, controller: str) -> np.ndarray:
        """All of a controller's errors, every cell together [mm]."""
        return np.concatenate(self.errors[controller])


def iqm(values: np.ndarray, axis: int = -1) -> float | np.ndarray:
    """The interquartile mean: the mean of the middle half, a quarter trimmed at each end."""
    values = np.asarray(values, dtype=float)
    if values.shape[axis] == 0:
        return math.nan
    out = scipy.stats.trim_mean(values, 0.25, axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def _bootstrap(samples: tuple[np.ndarray, ...], statistic, seed: int) -> Interval:
    """``statistic(*samples, axis=-1)`` and its interval (vectorised over resamples)."""
    estimate = float(statistic(*samples, axis=-1))
    if any(len(s) < 2 for s in samples) or not math.isfinite(estimate):
        return Interval(estimate, math.nan, math.nan)
    with np.errstate(invalid="ignore"):  # resamples of stopped runs: an infinite spread
        result = scipy.stats.bootstrap(samples, statistic, vectorized=True, paired=False,
                                       n_resamples=N_RESAMPLES, confidence_level=CONFIDENCE,
                                       method="percentile", rng=np.random.default_rng(seed))
    low, high = result.confidence_interval
    return Interval(estimate, float(low), float(high))


def _pooled_iqm(*cells: np.ndarray, axis: int = -1):
    return iqm(np.concatenate(cells, axis=axis), axis=axis)


def iqm_interval(strata: Strata, controller: str, seed: int = 0) -> Interval:
    """A controller's IQM over every run [mm], with its stratified-bootstrap interval."""
    return _bootstrap(strata.errors[controller], _pooled_iqm, seed)


def performance_profile(strata: Strata, controller: str, thresholds: np.ndarray
                        ) -> np.ndarray:
    """The share of a controller's runs with an error at most each threshold [-]."""
    runs = np.sort(strata.runs(controller))
    return np.searchsorted(runs, np.asarray(thresholds, dtype=float), side="right") / len(runs)


def beats(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X < Y) + P(X = Y) / 2 for a run of each: the Mann-Whitney U over n m.

    Over the last axis of each; two stopped runs (inf and inf) tie.
    """
    x, y = np.asarray(x)[..., :, None], np.asarray(y)[..., None, :]
    return (x < y).mean(axis=(-2, -1)) + 0.5 * (x == y).mean(axis=(-2, -1))


def probability_of_improvement(strata: Strata, x: str, y: str, seed: int = 0) -> Interval:
    """P(a run of ``x`` has a lower error than one of ``y`` in the same cell), over cells."""
    cells = len(strata.cells)

    def statistic(*samples, axis=-1):
        return np.mean([beats(samples[k], samples[cells + k]) for k in range(cells)], axis=0)

    return _bootstrap(strata.errors[x] + strata.errors[y], statistic, seed)


@dataclass(frozen=True)
class StudyStatistics:
    """A study's IQMs, performance profiles and pairwise probabilities of improvement."""

    controllers: tuple[str, ...]
    iqm: dict[str, Interval]
    thresholds: np.ndarray  # [mm]
    profiles: dict[str, np.ndarray]  # share of runs at most each threshold [-]
    improvement: dict[tuple[str, str], Interval]  # P(row beats column)

    def to_json(self) -> dict:
        """Plain data for ``statistics.json``."""
        def interval(i: Interval) -> dict:
            return {"estimate": _finite(i.estimate), "low": _finite(i.low),
                    "high": _finite(i.high)}
        return {"method": {"interval": "stratified bootstrap (cells as strata), percentile",
                           "resamples": N_RESAMPLES, "confidence": CONFIDENCE,
                           "stopped_runs": "infinite error"},
                "iqm_mm": {c: interval(self.iqm[c]) for c in self.controllers},
                "performance_profile": {"thresholds_mm": self.thresholds.tolist(),
                                        **{c: self.profiles[c].tolist()
                                           for c in self.controllers}},
                "probability_of_improvement": [
                    {"x": x, "y": y, **interval(v)} for (x, y), v in self.improvement.items()]}


def _finite(value: float) -> float | str | None:
    if math.isnan(value):
        return None
    return value if math.isfinite(value) else "inf"


def study_statistics(records: list[dict], metric: str, controllers: tuple[str, ...],
                     seed: int = 0) -> StudyStatistics:
    """IQM intervals, profiles on a log grid of thresholds, and every pair's P(X < Y)."""
    strata = Strata.from_records(records, metric)
    controllers = tuple(c for c in controllers if c in strata.errors)
    finite = np.concatenate([r[np.isfinite(r)] for r in map(strata.runs, controllers)])
    positive = finite[finite > 0]
    lo, hi = (float(positive.min()), float(positive.max())) if len(positive) else (1e-3, 1.0)
    thresholds = np.geomspace(lo, hi * 1.0001, 200)
    return StudyStatistics(
        controllers,
        {c: iqm_interval(strata, c, seed) for c in controllers},
        thresholds,
        {c: performance_profile(strata, c, thresholds) for c in controllers},
        _every_pair(strata, controllers, seed))


def _every_pair(strata: Strata, controllers: tuple[str, ...], seed: int
                ) -> dict[tuple[str, str], Interval]:
    """P(x beats y) for every ordered pair; P(y beats x) = 1 - P(x beats y), ties halved."""
    out = {}
    for i, x in enumerate(controllers):
        for y in controllers[i + 1:]:
            p = probability_of_improvement(strata, x, y, seed)
            out[(x, y)] = p
            out[(y, x)] = Interval(1.0 - p.estimate, 1.0 - p.high, 1.0 - p.low)
    return out
