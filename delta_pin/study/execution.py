"""How one task runs: its controller, context and plant, and the record it leaves."""

from __future__ import annotations

import contextlib
import dataclasses
import time
from functools import lru_cache

import numpy as np

from ..analysis.metrics import compute_metrics
from ..controllers import Controller, ControllerContext, ControllerSpec
from ..exceptions import ConfigError, DeltaPinError, ParameterError
from ..robot.parameters import FrictionParameters
from ..robot.robot_file import RobotSpec
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import Trajectory, joint_reference
from .config import DEFAULT_SETUP, StudyConfig, StudySetup
from .sweeps import task_settings
from .tasks import RunTask, iter_tasks, nominal_task, task_dict


@lru_cache(maxsize=16)
def _reference(trajectory: Trajectory, robot: RobotSpec, duration: float,
               sample_period: float):
    """The joint reference of a trajectory on a robot (cached).

    It depends only on the geometry, which no sweep changes, and is computed in closed
    form, so caching it cannot change a result.
    """
    settings = SimulationSettings(duration=duration, sample_period=sample_period)
    return joint_reference(trajectory, robot.geometry, settings.times())


def task_simulation_settings(task: RunTask) -> SimulationSettings:
    """The run's settings: the task's duration and seed, and every setting it carries."""
    return SimulationSettings(duration=task.duration, seed=task.seed,
                              **{name: getattr(task, name) for name in task_settings()})


def controller_spec(task: RunTask, setup: StudySetup) -> ControllerSpec:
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
    return ControllerContext(known_inertia=np.diag(known),
                             belief_parameters=belief, friction=robot.friction_parameters,
                             plant_model=plant, plant_friction=plant_friction,
                             belief_urdf=robot.urdf)


def nominal_controller(config: StudyConfig, label: str) -> tuple[Controller, float]:
    """``label``'s controller at the study's nominal point, and its sample period [s].

    Raises:
        ParameterError: for a label that is not one of the study's controllers.

    """
    if label not in config.controllers:
        raise ParameterError("--controller", label, f"one of the study's controllers "
                                                    f"{list(config.controllers)}")
    task = nominal_task(config, label, config.seed, f"nominal-{label}")
    setup = config.setup
    plant = setup.robot.nominal_model
    controller = controller_spec(task, setup).build(
        _context(task, setup, plant, setup.robot.friction_parameters))
    return controller, task.sample_period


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


def simulate_task(task: RunTask, setup: StudySetup | None = None,
                  friction: FrictionParameters | None = None,
                  initial_theta: np.ndarray | None = None):
    """Run one task's simulation; return ``(result, plant model)``.

    ``friction`` replaces the plant's (the robot's scaled by the task's factor) and
    ``initial_theta`` [rad] the path's start when given: a candidate robot's, started where a
    log starts, as identification's instruments need.

    Raises:
        DeltaPinError: when the run stops early; its ``partial`` holds what it had logged.

    """
    setup = setup or DEFAULT_SETUP
    # Fresh models for every run: a model's warm-start state must not carry from one run
    # to the next, or results would depend on which worker ran what before.
    plant = setup.robot.plant_model(task.payload)
    if friction is None:
        friction = setup.robot.friction_parameters.scaled(task.friction_factor)
    settings = task_simulation_settings(task)
    trajectory = setup.trajectory(task.trajectory)
    reference = _reference(trajectory, setup.robot, task.duration, task.sample_period)
    start = trajectory.initial_theta(setup.robot.geometry)  # a joint path starts where it does
    if initial_theta is not None:
        start = np.asarray(initial_theta, dtype=float)
    if start is not None:
        settings = dataclasses.replace(settings, initial_theta=tuple(start))
    controller = controller_spec(task, setup).build(_context(task, setup, plant, friction))
    result = simulate(plant, controller, reference, settings, friction,
                      known_inertia=setup.robot.known_inertia, label=task.run_id)
    return result, plant


class RunTimeout(BaseException):  # noqa: N818 (a stop, not an error a run may catch)
    """Raised in a run that took longer than the run timeout.

    A BaseException, so that a controller's ``except Exception`` cannot swallow it.
    """


def failed_record(task: RunTask, setup: StudySetup, error: str, elapsed: float) -> dict:
    """The record of a run that did not end by itself (its worker died, or it timed out)."""
    record = {"run_id": task.run_id, "task": task_dict(task), "metrics": None,
              "error": error, "elapsed_s": elapsed}
    with contextlib.suppress(Exception):
        record["spec"] = run_spec(task, setup)
    return record


def execute(task: RunTask, setup: StudySetup | None = None) -> dict:
    """Run one task; return its record (metrics, or the error that stopped it).

    Whatever the run raises is its own failure, recorded: an error, and also a
    ``SystemExit`` or a ``KeyboardInterrupt`` raised by a controller (the user's Ctrl-C
    reaches a study's parent as a signal of its own, never as one of these).
    """
    setup = setup or DEFAULT_SETUP
    start = time.perf_counter()
    record = {"run_id": task.run_id, "task": task_dict(task), "metrics": None, "error": None}
    try:
        record["spec"] = run_spec(task, setup)
        try:
            result, _ = simulate_task(task, setup)
            record["plant_backend"] = result.config["plant_backend"]
            record["loop"] = result.config["loop"]
            if "saturated_samples" in result.config:  # a run under a torque limit
                record["saturated_samples"] = result.config["saturated_samples"]
            record["metrics"] = compute_metrics(result).to_dict()
        except DeltaPinError as exc:
            partial = getattr(exc, "partial", None)
            record["error"] = f"{type(exc).__name__}: {exc}"
            if partial is not None and partial.n:
                record["failed_at_s"] = float(partial.t[-1])
    except RunTimeout as exc:
        record["error"] = f"RunTimeout: {exc}"
    except (Exception, SystemExit, KeyboardInterrupt) as exc:  # the run's own: recorded
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        record["error"] = (f"{what} (raised by the run)"
                           if isinstance(exc, SystemExit | KeyboardInterrupt) else what)
    record["elapsed_s"] = time.perf_counter() - start
    return record


