"""The sampled closed loop: exact plant, zero-order hold, noisy angle measurements.

At each sample t_k = k T: the controller is given t_k, theta(t_k) plus seeded Gaussian
noise, and the reference at t_k; its torque is held over [t_k, t_k+1) while the plant is
integrated, by default with the multirate scheme (:mod:`delta_pin.simulation.multirate`:
the exact constrained dynamics' slow terms at three nodes per interval, the friction
resolved by fine steps, the end assembled on the closures), or by RK4 on the whole tree
projected onto the closures after every step (:mod:`delta_pin.simulation.plant`). The true
zeta at the sample is I theta_ddot(t_k) - tau_k, with theta_ddot the plant's own
acceleration under tau_k.
The plant runs in the compiled kernel when it can be built (``delta_pin.simulation.native``),
else in Python; the run's ``config["plant_backend"]`` says which, and
``config["integration"]`` the scheme and its steps.

:func:`simulate` is a sequence of named steps: the reference (:func:`_reference`), the
plant (:func:`make_plant`), the run's record (:func:`_run_record`), the noise drawn before
the run (:func:`measurement_noise`), the loop (:class:`_Loop`, with the guards of
:class:`_Guards`) and the columns filled after it (:func:`_finish`).
"""

from __future__ import annotations

import functools
import inspect
import math
import sys
from dataclasses import asdict
from importlib import metadata

import numpy as np

from ..console import Progress
from ..controllers.base import Controller
from ..exceptions import (
    DeltaPinError,
    ParameterError,
    SimulationError,
    SingularConfigurationError,
)
from ..robot.contract import RobotModel, check_robot_model
from ..robot.kinematics import SINGULARITY_CONDITION_BOUND
from ..robot.parameters import FrictionParameters
from ..trajectories import Circle, JointReference, Trajectory, joint_reference
from .chain import Actuator, Sensor
from .compiled import CompiledLoop, choose_loop
from .outcome import PeriodOutcome
from .plants import check_plant, make_plant, period_call
from .result import SimulationResult
from .settings import SimulationSettings


def versions() -> dict[str, str]:
    """Versions of Python and the packages that determine a result."""
    return dict(_versions())  # a copy: a run's record is its own


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    # Read once a process: the metadata lookups cost about 2 ms, a tenth of a short run.
    out = [("python", sys.version.split()[0])]
    for package in ("delta-pin", "pin", "numpy"):
        try:
            out.append((package, metadata.version(package)))
        except metadata.PackageNotFoundError:
            out.append((package, "not installed"))
    return tuple(out)


def measurement_noise(settings: SimulationSettings, samples: int, n_joints: int
                      ) -> np.ndarray:
    """The angle noise of every sample (samples, n) [rad], drawn before the run.

    Seeded by ``settings.seed``: the same draws whatever the controller does, so that runs
    of different controllers with one seed see the same noise.
    """
    if settings.noise_variance > 0:
        return np.random.default_rng(settings.seed).normal(
            0.0, math.sqrt(settings.noise_variance), size=(samples, n_joints))
    return np.zeros((samples, n_joints))


def _plant_friction(friction: FrictionParameters | None, n_joints: int) -> FrictionParameters:
    if friction is not None:
        return friction
    if n_joints != 3:
        raise ParameterError("friction", None, f"friction for the {n_joints} joints "
                                               "(Table I describes the Delta's three)")
    return FrictionParameters()


def _reference(trajectory: Trajectory | JointReference | None, model: RobotModel,
               t: np.ndarray) -> JointReference:
    """The joint reference on the run's sample times ``t``."""
    if isinstance(trajectory, JointReference):
        if len(trajectory.t) != len(t) or not np.allclose(trajectory.t, t, rtol=0,
                                                          atol=1e-12):
            raise ParameterError("trajectory", "JointReference",
                                 f"a reference on this run's {len(t)} sample times")
        return trajectory
    if not hasattr(model, "geometry"):
        raise ParameterError("trajectory", trajectory, "a JointReference for a robot "
                                                       "without Delta kinematics")
    return joint_reference(trajectory or Circle(), model.geometry, t)


def _run_record(label: str, controller: Controller, settings: SimulationSettings,
                model: RobotModel, friction: FrictionParameters, trajectory: object,
                inertia: np.ndarray, backend: str, integration: dict, loop: str) -> dict:
    """What a run's ``config`` records: who ran, on what, how."""
    traj_info = (trajectory.describe() if isinstance(trajectory, Trajectory)
                 else Circle().describe() if trajectory is None else {"name": "joint_reference"})
    parameters = getattr(model, "parameters", None)
    convention = getattr(model, "joint_convention", None)
    plant = {"source": model.source, "mass_model": getattr(model, "mass_model", "urdf"),
             "parameters": None if parameters is None else parameters.as_dict()}
    if convention is not None and not convention.is_identity:  # a robot's own angles
        plant["joint_convention"] = convention.describe()
    return {
        "label": label,
        "controller": controller.describe(),
        "settings": asdict(settings),
        "plant": plant,
        "friction": friction.as_dict(),
        "trajectory": traj_info,
        "known_inertia_kg_m2": inertia.tolist(),
        "versions": versions(),
        "plant_backend": backend,
        "loop": loop,
        "integration": integration,
    }


class _Guards:
    """The checks after each period: closures, workspace, conditioning (stop on failure)."""

    def __init__(self, settings: SimulationSettings, model: RobotModel) -> None:
        self.closure_bound = settings.closure_bound
        self.max_angle = settings.max_joint_angle
        self.check_every = settings.check_every
        self.rcond_bound = 1.0 / SINGULARITY_CONDITION_BOUND
        self.geometry = getattr(model, "geometry", None)

    def check(self, k: int, t_end: float, step: PeriodOutcome, theta_next: np.ndarray) -> None:
        """Raise when the period ending at ``t_end`` broke a bound.

        Raises:
            SimulationError: a closure residual or a joint angle beyond its bound.
            SingularConfigurationError: the passive block near a singularity.

        """
        if step.residual_before > self.closure_bound:
            raise SimulationError(t_end, f"closure residual {step.residual_before:.3g} m "
                                         f"exceeds {self.closure_bound:.3g} m")
        if max(map(abs, theta_next.tolist())) > self.max_angle:
            raise SimulationError(t_end, f"theta = {theta_next} rad left the "
                                         f"workspace |theta_i| <= {self.max_angle} rad")
        if step.rcond < self.rcond_bound:  # NaN (Python plant) compares False
            raise SingularConfigurationError(theta_next, 1.0 / step.rcond,
                                             SINGULARITY_CONDITION_BOUND,
                                             "parallel (passive closure block)")
        if self.geometry is not None and k % self.check_every == 0:
            self.geometry.check_conditioning(theta_next, step.platform)


def _check_torque(tau: np.ndarray, n_joints: int, tk: float, name: str) -> None:
    # A float sum of the torques is finite unless one is not (or they overflow, which the
    # exact test below tells apart): a twentieth of np.isfinite's cost.
    if tau.shape != (n_joints,) or not math.isfinite(sum(tau.tolist())):
        if tau.shape != (n_joints,) or not np.isfinite(tau).all():
            raise SimulationError(tk, f"controller {name!r} returned torque {tau!r}; "
                                      f"expected {n_joints} finite values")


class _Loop:
    """The sampled loop over one run's arrays.

    What the loop reads is bound here, before it starts: it runs once a sample, and the
    per-sample Python is as much as the plant's own work (docs/history/speed.md). Each
    sample is logged before the plant runs, so that no plant's work on its arguments can
    reach the log. ``k`` is the sample being run and ``logged`` the samples logged, when it
    stops. The sensor and actuator chain (:mod:`.chain`) sits between the plant and the
    controller; ideal, it passes the angles and torques through unchanged.
    """

    def __init__(self, out: SimulationResult, controller: Controller, model: RobotModel,
                 settings: SimulationSettings, advance, steps: tuple, sensor: Sensor,
                 actuator: Actuator) -> None:
        self.out, self.controller, self.model = out, controller, model
        self.settings, self.advance, self.steps = settings, advance, steps
        self.sensor, self.actuator = sensor, actuator
        self.k = self.logged = 0

    def run(self, state, t: np.ndarray, ref: JointReference, bar: Progress,
            progress: bool) -> None:
        """Run every sample (or raise, with ``k`` and ``logged`` telling where)."""
        out, controller, model = self.out, self.controller, self.model
        n_samples, n_joints = out.theta.shape
        update, name = controller.update, controller.name
        times = t.tolist()
        period = self.settings.sample_period
        advance, steps = self.advance, self.steps
        measure, actuate = self.sensor.measure, self.actuator.period
        guards = _Guards(self.settings, model)
        act = _index(model.idx_act)
        q, v = state.q, state.v
        residual, platform = state.closure_residual, state.platform_position
        ref_theta, ref_theta_dot, ref_theta_ddot = ref.theta, ref.theta_dot, ref.theta_ddot
        logs = {key: getattr(out, key) for key in ("zeta_hat", "x1_hat", "x2_hat", "gain")}
        log_theta, log_theta_dot, log_theta_ddot = out.theta, out.theta_dot, out.theta_ddot
        log_tau, log_command = out.tau, out.tau_command
        log_platform, log_residual = out.platform, out.closure_residual
        shown = max(n_samples // 200, 1)  # the bar moves every half per cent, not every sample
        for k in range(n_samples):
            self.k = k
            theta, theta_dot = q[act], v[act]
            tk = times[k]
            command = np.asarray(update(tk, measure(k, theta), ref_theta[k], ref_theta_dot[k],
                                        ref_theta_ddot[k]), dtype=float)
            _check_torque(command, n_joints, tk, name)
            tau, target, lag = actuate(command)  # the applied torque at t_k, its target
            log_theta[k], log_theta_dot[k], log_tau[k] = theta, theta_dot, tau
            log_command[k] = command
            for key, value in controller.telemetry.items():
                column = logs.get(key)
                if column is not None:
                    column[k] = value
            log_platform[k] = platform
            log_residual[k] = residual
            step = (advance(q, v, target, period, *steps) if lag is None
                    else advance(q, v, target, period, *steps, lag=lag))
            log_theta_ddot[k] = step.a_start[act]
            self.logged = k + 1
            q, v, residual, platform = step.q, step.v, step.residual_before, step.platform
            guards.check(k, tk + period, step, q[act])
            if progress and ((k + 1) % shown == 0 or k + 1 == n_samples):
                bar.update(k + 1)


def simulate(plant_model: RobotModel, controller: Controller,
             trajectory: Trajectory | JointReference | None = None,
             settings: SimulationSettings | None = None,
             friction: FrictionParameters | None = None, known_inertia: np.ndarray | None = None,
             progress: bool = False, label: str | None = None,
             plant: object | None = None) -> SimulationResult:
    """Run ``controller`` on the exact ``plant_model`` with friction and noisy angles.

    Args:
        plant_model: the plant (the distributed model is the ground truth); a
            :class:`~delta_pin.robot.contract.RobotModel`.
        controller: any :class:`Controller`; it only ever sees measured angles.
        trajectory: a reference (default the paper's circle; a Cartesian path, or a joint
            path, on which the robot starts at its first sample unless
            ``settings.initial_theta`` says otherwise) or a precomputed
            :class:`JointReference` on this run's sample times.
        settings: sampling, noise, seed and guards.
        friction: the plant's friction (Table I when None; ``FrictionParameters.none()``
            for none).
        known_inertia: the I used for the logged true zeta = I theta_ddot - tau (the plant
            model's own when None).
        progress: show a progress bar on stderr.
        label: name of the run in records and the progress bar.
        plant: a ready plant with ``advance()`` (for instance MuJoCo's, from
            ``delta_pin.bench``) instead of the one ``settings.backend`` selects.

    Raises:
        ParameterError: before the run, for a model, plant, controller or reference that
            does not fit (one line naming it).
        TrajectoryError: before the run, when the reference leaves the workspace.
        SimulationError: when the run leaves the workspace, becomes non-finite or breaks
            the closure bound; its ``partial`` holds every sample logged until then.

    """
    settings = settings or SimulationSettings()
    check_robot_model(plant_model, "plant_model")
    if not isinstance(controller, Controller):
        raise ParameterError("controller", type(controller).__name__,
                             "a delta_pin.controllers.Controller")
    n_joints = int(plant_model.known_inertia.shape[0])
    friction = _plant_friction(friction, n_joints)
    t = settings.times()
    ref = _reference(trajectory, plant_model, t)
    if plant is None:
        plant, backend = make_plant(plant_model, friction, settings.backend)
    else:
        check_plant(plant)
        backend = type(plant).__name__
    # MuJoCo's plant and the serial arm's have one scheme of their own (``advance``).
    _, advance, steps, plan = period_call(plant, settings)
    inertia = np.diag(plant_model.known_inertia if known_inertia is None
                      else np.asarray(known_inertia, dtype=float))
    # A plant with an integrator of its own (MuJoCo's) describes it; ours follow plan.
    integration = plant.integration_info() if hasattr(plant, "integration_info") else plan
    label = label or controller.name
    controller.reset(settings.sample_period)  # before the loop is chosen: it builds its terms
    loop_kind = choose_loop(settings, controller, plant)
    config = _run_record(label, controller, settings, plant_model, friction, trajectory,
                         inertia, backend, integration, loop_kind)
    out = SimulationResult.empty(len(t), config, n_joints)
    sensor = Sensor(settings, measurement_noise(settings, len(t), n_joints))
    actuator = Actuator(settings, n_joints)
    if actuator.rate and not _takes_lag(plant):
        raise ParameterError("actuator_bandwidth", settings.actuator_bandwidth,
                             f"none for {backend}'s plant, which holds the torque over a "
                             "period (the project's plants integrate the lag)")
    start = (trajectory.initial_theta(plant_model.geometry)
             if isinstance(trajectory, Trajectory) and hasattr(plant_model, "geometry") else None)
    state = plant_model.full_state(_initial_theta(settings, n_joints, start))
    bar = Progress(label, len(t), progress, unit="sample", fractions=(1.0,))
    loop = (CompiledLoop(out, controller, plant_model, settings, plant, integration, sensor,
                         actuator) if loop_kind == "native"
            else _Loop(out, controller, plant_model, settings, advance, steps, sensor, actuator))

    def finish(n: int) -> SimulationResult:
        if actuator.limit is not None:
            config["saturated_samples"] = actuator.saturated
        return _finish(out, n, t, ref, sensor, inertia, friction)

    try:
        loop.run(state, t, ref, bar, progress)
    except SimulationError as exc:
        exc.partial = finish(loop.logged).truncated(loop.logged, str(exc))
        raise
    except DeltaPinError as exc:
        raise SimulationError(t[loop.k], f"{type(exc).__name__}: {exc}", finish(
            loop.logged).truncated(loop.logged, str(exc))) from exc
    finally:
        bar.close()
    return finish(len(t))


def _takes_lag(plant: object) -> bool:
    """Whether ``plant``'s period methods integrate an actuator lag (a ``lag`` argument)."""
    return "lag" in inspect.signature(plant.advance).parameters


def _initial_theta(settings: SimulationSettings, n_joints: int,
                   start: np.ndarray | None = None) -> np.ndarray:
    """The robot's angles at t = 0: the settings', else the reference's start, else zeros."""
    if settings.initial_theta is not None:
        theta0 = np.asarray(settings.initial_theta, dtype=float)
    else:
        theta0 = np.zeros(n_joints) if start is None else np.asarray(start, dtype=float)
    if theta0.shape != (n_joints,):
        raise ParameterError("initial_theta", settings.initial_theta, f"{n_joints} angles in rad")
    return theta0


def _index(indices: np.ndarray) -> slice | np.ndarray:
    """``indices`` as a slice where they are evenly spaced and increasing, else an array.

    The Delta's actuated joints are every third coordinate, and a slice reads them as a
    view at a third of an index array's cost.
    """
    idx = np.asarray(indices).tolist()
    if len(idx) > 1 and idx[0] >= 0 and idx[1] > idx[0] and idx == list(
            range(idx[0], idx[-1] + 1, idx[1] - idx[0])):
        return slice(idx[0], idx[-1] + 1, idx[1] - idx[0])
    return np.asarray(indices)


def _finish(out: SimulationResult, n: int, t: np.ndarray, ref: JointReference,
            sensor: Sensor, inertia: np.ndarray, friction: FrictionParameters
            ) -> SimulationResult:
    """Fill the first ``n`` samples' columns that the loop does not write, in array calls.

    They are the sample times, the references, the measurements (what the controller was
    given: the true angles plus the same noise, through the sensor chain), the true zeta
    (with the applied torque) and the friction torque; each equals, to the bit, what the
    loop would have computed sample by sample.
    """
    out.t[:n] = t[:n]
    out.theta_ref[:n], out.theta_dot_ref[:n], out.platform_ref[:n] = (
        ref.theta[:n], ref.theta_dot[:n], ref.p[:n])
    out.theta_measured[:n] = sensor.received(out.theta, n)
    # Eq. (4) fixed (docs/reading-the-paper.md): zeta = I theta_ddot - tau.
    out.zeta[:n] = inertia * out.theta_ddot[:n] - out.tau[:n]
    out.friction[:n] = friction.torque(out.theta_dot[:n])
    return out
