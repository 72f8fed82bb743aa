"""The study's grid: one task per (cell, replicate, controller), and how to run one.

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
- ``noise``, ``sample_period``, ``trajectory``: the measurement, the period, the path.
- ``gain``: one parameter of one controller; the other controllers run unchanged.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from ..exceptions import ConfigError, DeltaPinError, ParameterError
from ..metrics import compute_metrics
from ..parameters import FrictionParameters
from ..simulation.simulator import SimulationSettings, simulate
from ..trajectories import CartesianTrajectory, joint_reference
from .config import DEFAULT_SETUP, StudyConfig, StudySetup
from .kinds import ControllerContext
from .robot import RobotSpec
from .sweeps import SWEEPS, Draws


@dataclass(frozen=True)
class RunTask:
    """Everything one run needs, as plain values.

    ``gains`` holds a gain axis's changes, (label, parameter, value), applied to that
    controller only; ``cell`` names a grid cell's factors. Both are left out of records
    and of ``results.csv`` when unused, so studies without them read as before.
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
    payload: float
    friction_factor: float
    mass_factors: tuple[float, float, float, float]
    inertia_factors: tuple[float, float, float]
    scheme: str = "multirate"
    gains: tuple[tuple[str, str, float], ...] = ()
    cell: str = ""

    @classmethod
    def from_dict(cls, data: dict) -> RunTask:
        """A task from its record (JSON lists back to tuples)."""
        def plain(v: object) -> object:
            return tuple(plain(x) for x in v) if isinstance(v, list) else v

        return cls(**{k: plain(v) for k, v in data.items()})


_OPTIONAL = {"gains": (), "cell": ""}


def task_dict(task: RunTask) -> dict:
    """The task as JSON-ready data, without the optional fields it does not use."""
    d = json.loads(json.dumps(asdict(task)))
    for key, empty in _OPTIONAL.items():
        if d.get(key) in (empty, list(empty) if isinstance(empty, tuple) else empty):
            d.pop(key, None)
    return d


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
                base = {"payload": 0.0, "friction_factor": 1.0,
                        "mass_factors": (1.0, 1.0, 1.0, 1.0),
                        "inertia_factors": (1.0, 1.0, 1.0),
                        "noise_variance": config.noise_variance,
                        "sample_period": config.sample_period,
                        "trajectory": config.trajectory,
                        "scheme": config.scheme}
                for kind, value, target in sweep.factors(li):
                    SWEEPS[kind].apply(base, value, target, draws, names)
                if sweep.is_grid:
                    base["cell"] = sweep.label(li)
                gains = base.pop("gains", ())
                for name in config.controllers:
                    run_id = f"{sweep.kind}-{li}-r{rep}-{name}"
                    mine = tuple(g for g in gains if g[0] == name)
                    yield RunTask(run_id=run_id, kind=sweep.kind, level_index=li,
                                  level=level, replicate=rep, controller=name,
                                  seed=seed, duration=config.duration, gains=mine, **base)


@lru_cache(maxsize=16)
def _reference(trajectory: CartesianTrajectory, robot: RobotSpec, duration: float,
               sample_period: float):
    """The joint reference of a trajectory on a robot (cached).

    It depends only on the geometry, which no sweep changes, and is computed in closed
    form, so caching it cannot change a result.
    """
    settings = SimulationSettings(duration=duration, sample_period=sample_period)
    return joint_reference(trajectory, robot.geometry, settings.times())


def controller_spec(task: RunTask, setup: StudySetup):
    """The controller of ``task``: its study spec with the task's gains applied."""
    spec = setup.controller(task.controller)
    for _, parameter, value in task.gains:
        spec = spec.with_parameter(parameter, value)
    return spec


def run_spec(task: RunTask, setup: StudySetup) -> dict:
    """What besides the task decides a run: the controller, the robot and the path."""
    return {"controller": controller_spec(task, setup).describe(),
            "robot": setup.robot.describe(),
            "trajectory": setup.trajectory(task.trajectory).describe()}


def _context(task: RunTask, setup: StudySetup, plant, plant_friction: FrictionParameters
             ) -> ControllerContext:
    robot = setup.robot
    belief = robot.belief(task.mass_factors)
    known = (belief.known_inertia if belief is not None
             else np.diag(robot.known_inertia)) * np.array(task.inertia_factors)
    return ControllerContext(sample_period=task.sample_period, known_inertia=np.diag(known),
                             belief_parameters=belief, friction=robot.friction_parameters,
                             plant_model=plant, plant_friction=plant_friction,
                             belief_urdf=robot.urdf)


def check_controllers(config: StudyConfig) -> None:
    """Build every controller of the study once, at its nominal point, before any run.

    Raises:
        ConfigError: naming the controller's key, when a factory fails or returns something
            that is not a Controller.

    """
    setup = config.setup
    plant = setup.robot.nominal_model
    nominal = next(iter_tasks(config))
    for label in config.controllers:
        task = dataclasses.replace(nominal, controller=label, gains=())
        spec = setup.controller(label)
        try:
            spec.build(_context(task, setup, plant, setup.robot.friction_parameters))
        except ConfigError:
            raise
        except Exception as exc:  # the user's factory, whatever it raises
            raise ConfigError(f"controllers.{label}", f"{spec.kind} failed to build "
                                                      f"({type(exc).__name__}: {exc})") from None


def simulate_task(task: RunTask, setup: StudySetup | None = None):
    """Run one task's simulation; return ``(result, plant model)``.

    Raises:
        DeltaPinError: when the run stops early; its ``partial`` holds what it had logged.

    """
    setup = setup or DEFAULT_SETUP
    # Fresh models for every run: a model's warm-start state must not carry from one run
    # to the next, or results would depend on which worker ran what before.
    plant = setup.robot.plant_model(task.payload)
    friction = setup.robot.friction_parameters.scaled(task.friction_factor)
    settings = SimulationSettings(duration=task.duration, sample_period=task.sample_period,
                                  noise_variance=task.noise_variance, seed=task.seed,
                                  scheme=task.scheme)
    reference = _reference(setup.trajectory(task.trajectory), setup.robot, task.duration,
                           task.sample_period)
    controller = controller_spec(task, setup).build(_context(task, setup, plant, friction))
    result = simulate(plant, controller, reference, settings, friction,
                      known_inertia=setup.robot.known_inertia, label=task.run_id)
    return result, plant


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


def execute(task: RunTask, setup: StudySetup | None = None) -> dict:
    """Run one task; return its record (metrics, or the error that stopped it)."""
    setup = setup or DEFAULT_SETUP
    start = time.perf_counter()
    record = {"run_id": task.run_id, "task": task_dict(task), "metrics": None, "error": None}
    try:
        record["spec"] = run_spec(task, setup)
        try:
            result, _ = simulate_task(task, setup)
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
    gains = d.pop("gains")
    if not d["cell"]:
        d.pop("cell")
    for label, parameter, value in gains:
        d[f"gain_{label}_{parameter}"] = value
    return d


__all__ = ["RunTask", "count_tasks", "describe_task", "execute",
           "expand", "iter_tasks", "run_spec", "task_dict"]
