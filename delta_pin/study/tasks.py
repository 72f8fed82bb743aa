"""A study's tasks: one per (cell, replicate, controller), as plain data.

Every task is plain data (it travels to worker processes and Dask workers, with the
study's :class:`~delta_pin.study.config.StudySetup`). Its noise seed and its random
mismatch draws depend only on the study seed, the axis, the cell and the replicate, so all
controllers in a cell see the same noise and the same wrong model (common random numbers),
and a rerun reproduces every number. What each factor changes is declared in
:mod:`delta_pin.study.sweeps`:

- ``payload``: the plant's platform carries ``level`` kg; no controller knows it.
- ``mass``: the controller's masses are (1 + level) times the truth, each with its own
  uniform jitter of +-``jitter``; the known I follows from them (Section 2's formula).
- ``friction``: the plant's friction is ``level`` times the robot's; computed torque
  "exact" knows it, "belief" assumes the robot's declared friction, "none" none.
- ``inertia``: the I the estimators (and nothing else) use is (1 + level) times the truth,
  jittered per joint.
- ``noise``, ``sample_period``, ``scheme``, ``trajectory``: the measurement, the period,
  the plant's integration, the path (the study's ``[nominal]`` values elsewhere).
- ``gain``: one parameter of one controller; the other controllers run unchanged.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass

import numpy as np

from ..exceptions import ParameterError
from .config import StudyConfig
from .sweeps import SWEEPS, Draws


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs, as plain values.

    The defaults are the nominal robot: no payload, the robot's friction and masses, the
    known I, an ideal sensor and actuator chain. ``gains`` holds a gain axis's changes,
    (label, parameter, value), applied to that controller only; ``cell`` names a grid
    cell's factors. These and the chain's settings are left out of records and of
    ``results.csv`` while they are at their defaults, so studies without them read as
    before.
    """

    run_id: str
    kind: str
    level_index: int
    level: float
    replicate: int
    controller: str
    seed: int
    duration: float
    noise_variance: float
    sample_period: float
    trajectory: str
    payload: float = 0.0
    friction_factor: float = 1.0
    mass_factors: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    inertia_factors: tuple[float, float, float] = (1.0, 1.0, 1.0)
    scheme: str = "multirate"
    gains: tuple[tuple[str, str, float], ...] = ()
    cell: str = ""
    encoder_counts: int | None = None
    measurement_delay: int = 0
    torque_limit: float | tuple[float, ...] | None = None
    actuator_bandwidth: float | None = None
    loop: str = "auto"

    @classmethod
    def from_dict(cls, data: dict) -> RunTask:
        """A task from its record (JSON lists back to tuples)."""
        def plain(v: object) -> object:
            return tuple(plain(x) for x in v) if isinstance(v, list) else v

        return cls(**{k: plain(v) for k, v in data.items()})


#: The fields left out of a record while at these values (a study that does not use them
#: reads as before they existed).
_OPTIONAL = {"gains": (), "cell": "", "encoder_counts": None, "measurement_delay": 0,
             "torque_limit": None, "actuator_bandwidth": None, "loop": "auto"}


def _drop_unused(d: dict, keep: frozenset = frozenset()) -> dict:
    for key, empty in _OPTIONAL.items():
        if key in d and key not in keep and d[key] in (
                empty, list(empty) if isinstance(empty, tuple) else empty):
            del d[key]
    return d


def used_optional(tasks: list[dict]) -> frozenset:
    """The optional fields that some of ``tasks`` (task dicts) set."""
    return frozenset(k for d in tasks for k in d if k in _OPTIONAL)


def task_dict(task: RunTask) -> dict:
    """The task as JSON-ready data, without the optional fields it does not use."""
    return _drop_unused(json.loads(json.dumps(asdict(task))))


def nominal_values(config: StudyConfig) -> dict[str, object]:
    """The task values of the study's nominal point: its ``[nominal]`` settings.

    The robot's own values (no payload, no mismatch) are :class:`RunTask`'s defaults.
    """
    return dict(config.nominal)


def nominal_task(config: StudyConfig, label: str, seed: int, run_id: str) -> RunTask:
    """The study's nominal point for ``label``, with noise seed ``seed``."""
    return RunTask(run_id=run_id, kind="nominal", level_index=0, level=0.0, replicate=0,
                   controller=label, seed=seed, duration=config.duration,
                   **nominal_values(config))


def _seed(base: int, *parts: object) -> int:
    text = "/".join(str(p) for p in (base, *parts))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


def count_tasks(config: StudyConfig) -> int:
    """The number of tasks of the study, without making them."""
    return sum(len(s.levels) for s in config.sweeps) * config.replicates \
        * len(config.controllers)


def expand(config: StudyConfig) -> list[RunTask]:
    """All tasks of the study, in a fixed order."""
    return list(iter_tasks(config))


def iter_tasks(config: StudyConfig) -> Iterator[RunTask]:
    """The tasks of the study one at a time, in :func:`expand`'s order."""
    names = config.trajectory_names
    for sweep in config.sweeps:
        for li, level in enumerate(sweep.levels):
            for rep in range(config.replicates):
                # Along a gain axis every level sees the same noise and draws, so that only
                # the gain differs between its cells.
                seed = (_seed(config.seed, sweep.kind, rep) if sweep.kind.startswith("gain-")
                        else _seed(config.seed, sweep.kind, li, rep))
                rng = np.random.default_rng(seed)
                draws = Draws(rng.uniform(-sweep.jitter, sweep.jitter, 4),
                              rng.uniform(-sweep.jitter, sweep.jitter, 3))
                base = nominal_values(config)
                for kind, value, target in sweep.factors(li):
                    factor = SWEEPS[kind]
                    choices = factor.choices(names) if factor.choices else names
                    factor.apply(base, value, target, draws, choices)
                if sweep.is_grid:
                    base["cell"] = sweep.label(li)
                gains = base.pop("gains", ())
                for name in config.controllers:
                    run_id = f"{sweep.kind}-{li}-r{rep}-{name}"
                    mine = tuple(g for g in gains if g[0] == name)
                    yield RunTask(run_id=run_id, kind=sweep.kind, level_index=li,
                                  level=level, replicate=rep, controller=name,
                                  seed=seed, duration=config.duration, gains=mine, **base)


def find_task(config: StudyConfig, run_id: str) -> RunTask:
    """The task of ``config`` whose run id is ``run_id``.

    Raises:
        ParameterError: naming the id and a few of the study's.

    """
    first = []
    for task in iter_tasks(config):
        if task.run_id == run_id:
            return task
        if len(first) < 3:
            first.append(task.run_id)
    raise ParameterError("run id", run_id, f"a run of study {config.name!r} (its "
                                           f"{count_tasks(config)} runs are named like "
                                           f"{', '.join(first)}; see results.csv)")


def describe_task(task: RunTask, keep: frozenset = frozenset()) -> dict:
    """The task as a flat dictionary (for the results table).

    The optional fields are left out at their defaults, except those in ``keep`` (the ones
    some task of the same table sets, so that every row has the same columns).
    """
    d = dataclasses.asdict(task)
    for key in ("mass_factors", "inertia_factors"):
        for i, v in enumerate(d.pop(key)):
            d[f"{key[:-1]}_{i + 1}"] = v
    gains = d.pop("gains")
    d = _drop_unused(d, keep)
    if isinstance(d.get("torque_limit"), tuple):  # one limit per joint: one column each
        for i, v in enumerate(d.pop("torque_limit")):
            d[f"torque_limit_{i + 1}"] = v
    for label, parameter, value in gains:
        d[f"gain_{label}_{parameter}"] = value
    return d
