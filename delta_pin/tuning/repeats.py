"""One tuning repeated under several sampler seeds: how much of a tuned score is luck.

A tuning's result depends on its sampler's seed as well as on the controller: two seeds on
the same budget can land on different basins. ``delta-pin tune --repeats R`` runs the same
tuning (same seeds, budget, search space) under R sampler seeds, keeps the best repeat's
parameters, and reports every repeat's tuned score with their spread and best-so-far
curves, so that a ranking can be read against what the sampler alone moves.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import ParameterError
from ..study.config import StudyConfig
from .tuner import TuningResult, tune


@dataclass(frozen=True)
class RepeatedTuning:
    """R tunings of one controller that differ only in the sampler's seed.

    Attributes:
        results: one :class:`TuningResult` per repeat, repeat k seeded ``seed + k``.

    """

    results: tuple[TuningResult, ...]

    @property
    def scores(self) -> tuple[float, ...]:
        """Each repeat's tuned error, the mean over the tuning's seeds [mm]."""
        return tuple(r.best_error_ci()[0] for r in self.results)

    @property
    def best(self) -> TuningResult:
        """The repeat with the lowest tuned error (its parameters are the result)."""
        return min(self.results, key=lambda r: r.best_error_ci()[0])

    def spread(self) -> dict[str, float]:
        """The tuned error over the repeats [mm]: mean, sample SD (NaN for one), min, max."""
        scores = self.scores
        return {"mean": statistics.fmean(scores),
                "sd": statistics.stdev(scores) if len(scores) > 1 else math.nan,
                "min": min(scores), "max": max(scores)}


def repeat_folder(out: Path, k: int, repeats: int) -> Path:
    """Where repeat ``k`` keeps its storage and outputs: OUT itself for a single tuning."""
    return out if repeats == 1 else out / "repeats" / str(k)


def tune_repeated(config: StudyConfig, label: str, out: str | Path, repeats: int,
                  seed: int | None = None, storage: str | None = None,
                  **kwargs) -> RepeatedTuning:
    """Tune ``label`` ``repeats`` times, repeat k with the sampler seeded ``seed + k``.

    ``seed`` defaults to the study's; the other keywords are :func:`tune`'s. A single
    repeat is exactly ``tune``. With more, repeat k lives in ``OUT/repeats/<k>/`` (or, with
    a shared ``storage``, under the study name suffixed ``/repeat-<k>``), so an interrupted
    set resumes repeat by repeat.

    Raises:
        ParameterError: for a repeat count below 1, and as :func:`tune`.
        TuningError: as :func:`tune`, for the first repeat none of whose trials succeeds.

    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ParameterError("--repeats", repeats, "an integer >= 1 (sampler seeds)")
    base = config.seed if seed is None else seed
    out = Path(out)
    results = []
    for k in range(repeats):
        results.append(tune(config, label, repeat_folder(out, k, repeats), seed=base + k,
                            storage=storage, study_suffix=f"/repeat-{k}" if repeats > 1
                            else "", **kwargs))
    return RepeatedTuning(tuple(results))
