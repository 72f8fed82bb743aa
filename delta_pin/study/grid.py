"""The study's grid: one task per (sweep level, replicate, controller), and how to run one.

Every task is plain data (it travels to worker processes and Dask workers). Its noise seed
and its random mismatch draws depend only on the study seed, the sweep, the level and the
replicate, so all controllers in a cell see the same noise and the same wrong model
(common random numbers), and a rerun reproduces every number.

What a sweep changes:

- ``payload``: the plant's platform carries ``level`` kg; no controller knows it.
- ``mass``: the controller's masses are (1 + level) times the truth, each with its own
  uniform jitter of +-``jitter``; the known I follows from them (Section 2's formula).
- ``friction``: the plant's friction is ``level`` times Table I; computed torque "exact"
  knows it, "model" and "lumped" assume Table I, "no_friction" none.
- ``inertia``: the I the estimators (and nothing else) use is (1 + level) times the truth,
  jittered per joint.
- ``noise``, ``sample_period``, ``trajectory``: the measurement, the period, the path.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from ..controllers import (
    CompensatedPD,
    ComputedTorqueController,
    PDController,
    VirtualSensorController,
)
from ..exceptions import DeltaPinError
from ..kinematics import DeltaGeometry
from ..metrics import compute_metrics
from ..model import DeltaModel
from ..observers import AdaptiveGain, ObserverGains
from ..observers.estimators import ESTIMATORS
from ..parameters import DeltaParameters, FrictionParameters
from ..simulation.simulator import SimulationSettings, simulate
from ..trajectories import Circle, PickAndPlace, joint_reference
from .config import TRAJECTORY_NAMES, StudyConfig

_MASSES = ("upper_arm_mass", "lower_arm_mass", "platform_mass", "elbow_mass")


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs, as plain values."""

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
    payload: float
    friction_factor: float
    mass_factors: tuple[float, float, float, float]
    inertia_factors: tuple[float, float, float]
    scheme: str = "multirate"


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
    for sweep in config.sweeps:
        for li, level in enumerate(sweep.levels):
            for rep in range(config.replicates):
                seed = _seed(config.seed, sweep.kind, li, rep)
                rng = np.random.default_rng(seed)
                jit_m = rng.uniform(-sweep.jitter, sweep.jitter, 4)
                jit_i = rng.uniform(-sweep.jitter, sweep.jitter, 3)
                base = {"payload": 0.0, "friction_factor": 1.0,
                        "mass_factors": (1.0, 1.0, 1.0, 1.0),
                        "inertia_factors": (1.0, 1.0, 1.0),
                        "noise_variance": config.noise_variance,
                        "sample_period": config.sample_period,
                        "trajectory": config.trajectory,
                        "scheme": config.scheme}
                if sweep.kind == "payload":
                    base["payload"] = level
                elif sweep.kind == "mass":
                    base["mass_factors"] = tuple(float(x) for x in (1 + level) * (1 + jit_m))
                elif sweep.kind == "friction":
                    base["friction_factor"] = level
                elif sweep.kind == "inertia":
                    base["inertia_factors"] = tuple(float(x) for x in (1 + level) * (1 + jit_i))
                elif sweep.kind == "noise":
                    base["noise_variance"] = level
                elif sweep.kind == "sample_period":
                    base["sample_period"] = level
                elif sweep.kind == "trajectory":
                    base["trajectory"] = TRAJECTORY_NAMES[int(level)]
                for name in config.controllers:
                    run_id = f"{sweep.kind}-{li}-r{rep}-{name}"
                    yield RunTask(run_id=run_id, kind=sweep.kind, level_index=li,
                                  level=level, replicate=rep, controller=name,
                                  seed=seed, duration=config.duration, **base)


def _trajectory(name: str):
    return {"circle": Circle(), "fast_circle": Circle(period=0.5),
            "pick_and_place": PickAndPlace()}[name]


@lru_cache(maxsize=16)
def _reference(trajectory: str, duration: float, sample_period: float):
    """The joint reference of a trajectory (cached).

    It depends only on the geometry, which no sweep changes, and is computed in closed
    form, so caching it cannot change a result.
    """
    geometry = DeltaGeometry.from_parameters(DeltaParameters())
    settings = SimulationSettings(duration=duration, sample_period=sample_period)
    return joint_reference(_trajectory(trajectory), geometry, settings.times())


def _controller(task: RunTask, plant: DeltaModel, plant_friction: FrictionParameters):
    nominal = DeltaParameters()
    belief = nominal.replace(**{m: getattr(nominal, m) * f
                                for m, f in zip(_MASSES, task.mass_factors, strict=True)})
    known = belief.known_inertia * np.array(task.inertia_factors)
    name = task.controller
    if name == "pd_only":
        return PDController()
    if name.startswith("computed_torque"):
        if name == "computed_torque_exact":
            return ComputedTorqueController(plant, plant_friction)
        mass_model = "lumped" if name == "computed_torque_lumped" else "distributed"
        model = DeltaModel.from_parameters(belief, mass_model)
        friction = None if name == "computed_torque_no_friction" else FrictionParameters()
        return ComputedTorqueController(model, friction)
    if name.startswith("virtual_sensor"):
        form = "standard" if "standard" in name else "as_printed"
        adaptive = AdaptiveGain(enabled=False) if name.endswith("_k1") else AdaptiveGain()
        controller = VirtualSensorController(np.diag(known), observer=ObserverGains(z2_form=form),
                                             adaptive=adaptive)
        controller.name = name
        return controller
    estimator = ESTIMATORS[name](np.diag(known))
    return CompensatedPD(estimator, adaptive=AdaptiveGain(enabled=False), name=name)


def execute(task: RunTask) -> dict:
    """Run one task; return its record (metrics, or the error that stopped it)."""
    start = time.perf_counter()
    record = {"run_id": task.run_id, "task": asdict(task), "metrics": None, "error": None}
    try:
        # Fresh models for every run: a model's warm-start state must not carry from one run
        # to the next, or results would depend on which worker ran what before.
        plant = DeltaModel.from_parameters(DeltaParameters(payload_mass=task.payload))
        friction = FrictionParameters().scaled(task.friction_factor)
        settings = SimulationSettings(duration=task.duration, sample_period=task.sample_period,
                                      noise_variance=task.noise_variance, seed=task.seed,
                                      scheme=task.scheme)
        reference = _reference(task.trajectory, task.duration, task.sample_period)
        controller = _controller(task, plant, friction)
        try:
            result = simulate(plant, controller, reference, settings, friction,
                              known_inertia=DeltaParameters().known_inertia_matrix,
                              label=task.run_id)
            record["plant_backend"] = result.config["plant_backend"]
            record["metrics"] = compute_metrics(result).to_dict()
        except DeltaPinError as exc:
            partial = getattr(exc, "partial", None)
            record["error"] = f"{type(exc).__name__}: {exc}"
            if partial is not None and partial.n:
                record["failed_at_s"] = float(partial.t[-1])
    except Exception as exc:  # a broken run is recorded, the study goes on
        record["error"] = f"{type(exc).__name__}: {exc}"
    record["elapsed_s"] = time.perf_counter() - start
    return record


def describe_task(task: RunTask) -> dict:
    """The task as a flat dictionary (for the results table)."""
    d = dataclasses.asdict(task)
    for key in ("mass_factors", "inertia_factors"):
        for i, v in enumerate(d.pop(key)):
            d[f"{key[:-1]}_{i + 1}"] = v
    return d
