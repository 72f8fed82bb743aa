"""What a tuning trial measures: the study's nominal scenario, over K noise seeds.

A trial runs the controller at the study's nominal point (its robot, path, noise, period
and scheme; no payload, no mismatch) once per seed. The seeds are the same for every trial
and every controller (common random numbers), so trials differ only in their gains. The
error objective is the last-second platform-error RMS averaged over the seeds [mm]. A run
that stops fails the trial: its objectives are the stated penalties, so the optimiser
learns to avoid it.

The motors' limit (the URDF's ``effort``) is a constraint, not a cliff: a trial keeps its
measured objectives and records its torque excess, max over seeds and joints of
peak / limit - 1 (feasible at or below 0). The trial hands it to Optuna
(``Trial.set_constraint``), whose TPE ranks infeasible trials by how far they exceed, so
the landscape the sampler sees has no step at the limit; the tuned result is the best
feasible trial.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from ..controllers.registry import ControllerSpec
from ..exceptions import ParameterError
from ..study.config import StudyConfig
from ..study.execution import execute
from ..study.tasks import nominal_task

#: The objectives a tuning can minimise, and their units.
OBJECTIVES = {"error": "mm", "torque": "N m", "chattering": "N m"}
#: What a failed trial scores on each objective (far above any controller that tracks).
PENALTY = {"error": 1000.0, "torque": 1000.0, "chattering": 1000.0}


def parse_objectives(text: str) -> tuple[str, ...]:
    """``error``, ``error,torque`` or ``error,chattering`` as a tuple of names."""
    names = tuple(t.strip() for t in text.split(","))
    if names[0] != "error" or len(names) > 2 or any(n not in OBJECTIVES for n in names) \
            or len(set(names)) != len(names):
        raise ParameterError("--objective", text, "error, error,torque or error,chattering")
    return names


def tuning_seeds(config: StudyConfig, k: int) -> tuple[int, ...]:
    """K noise seeds from the study's seed: the same for every trial and controller."""
    return tuple(int.from_bytes(hashlib.sha256(f"{config.seed}/tune/{i}".encode())
                                .digest()[:4], "little") for i in range(k))


def torque_limit(config: StudyConfig) -> np.ndarray:
    """The motors' torque limit [N m], the ``effort`` of the robot's actuated joints."""
    model = config.setup.robot.nominal_model
    return np.asarray(model.model.effortLimit)[model.idx_act]


@dataclass(frozen=True)
class TrialOutcome:
    """One trial: its objectives and what each seed gave."""

    values: tuple[float, ...]
    errors_mm: tuple[float, ...]
    failure: str | None
    torque_excess: float = 0.0  # max over seeds and joints of peak / limit - 1 [-]
    over_limit: str | None = None  # the worst excess in words, when above the limit

    @property
    def mean_error_mm(self) -> float:
        """The error objective [mm]."""
        return self.values[0]


def evaluate(config: StudyConfig, spec: ControllerSpec, seeds: tuple[int, ...],
             objectives: tuple[str, ...], limit: np.ndarray) -> TrialOutcome:
    """Run ``spec`` at the nominal point once per seed; the trial's objectives."""
    setup = dataclasses.replace(config.setup, controllers=tuple(
        s for s in config.setup.controllers if s.label != spec.label) + (spec,))
    errors, torques, chatter, failure = [], [], [], None
    excess, over_limit = -math.inf, None
    limited = np.isfinite(limit)  # an infinite limit is none; a zero one is exceeded by any
    for seed in seeds:
        record = execute(nominal_task(config, spec.label, seed,
                                      f"tune-{spec.label}-{seed}"), setup)
        metrics = record["metrics"]
        if record["error"] is not None or metrics is None:
            failure = f"seed {seed}: {record['error'] or 'no metrics'}"
            break
        peak = np.asarray(metrics["torque_peak"])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(limited, np.divide(peak, limit), 0.0) - 1.0
        ratio = np.where(np.isnan(ratio), -1.0, ratio)  # 0 / 0: no torque against no limit
        j = int(np.argmax(ratio))
        if ratio[j] > excess:
            excess = float(ratio[j])
            if excess > 0:
                over_limit = (f"seed {seed}: joint {j + 1} torque {peak[j]:.3g} N m exceeds "
                              f"the motor limit {limit[j]:.3g} N m")
        errors.append(float(metrics["ee_error_rms_last_second_mm"]))
        torques.append(float(max(metrics["torque_rms"])))
        chatter.append(float(np.mean(metrics["chattering_index"])))
    if failure is not None or not errors or not all(math.isfinite(e) for e in errors):
        return TrialOutcome(tuple(PENALTY[o] for o in objectives), tuple(errors),
                            failure or "non-finite error")
    measured = {"error": float(np.mean(errors)), "torque": float(np.mean(torques)),
                "chattering": float(np.mean(chatter))}
    return TrialOutcome(tuple(measured[o] for o in objectives), tuple(errors), None,
                        min(excess, 1e300), over_limit)  # a zero limit: a finite excess


def mean_ci95(values: tuple[float, ...]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % Student-t confidence interval (NaN below 2)."""
    from ..study.report import t95

    n = len(values)
    mean = float(np.mean(values)) if n else math.nan
    half = t95(n - 1) * float(np.std(values, ddof=1)) / math.sqrt(n) if n > 1 else math.nan
    return mean, half
