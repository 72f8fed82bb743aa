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
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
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
from ..kinematics import SINGULARITY_CONDITION_BOUND
from ..model import DeltaModel
from ..parameters import FrictionParameters
from ..trajectories import CartesianTrajectory, Circle, JointReference, joint_reference
from .multirate import FRICTION_BAND, FRICTION_REFINE, FRICTION_RESOLUTION, FRICTION_STEPS
from .plant import ClosedChainPlant
from .result import SimulationResult

BACKENDS = ("auto", "native", "python")


@dataclass(frozen=True)
class Scheme:
    """One way of integrating the plant over a sample, declared once in :data:`SCHEME_TABLE`.

    Attributes:
        name: the name ``SimulationSettings.scheme`` takes.
        method: the plant's period method: ``advance_multirate`` or ``advance``.
        max_step: when ``substeps`` is None, the plant step is at most this [s], whatever
            the sampling.
        friction_refine: the default of ``SimulationSettings.friction_refine``.
        extrapolate: the multistep variant of the multirate scheme (one node an interval).
        summary: one line for the docs and the CLI's help.

    """

    name: str
    method: str
    max_step: float
    friction_refine: int
    extrapolate: bool
    summary: str


SCHEME_TABLE = {s.name: s for s in (
    Scheme("multirate", "advance_multirate", 1e-3, FRICTION_REFINE, False,
           "the slow terms exact at three nodes an interval; the default, and the reference"),
    Scheme("multistep", "advance_multirate", 1e-3, FRICTION_REFINE, True,
           "the slow terms extrapolated from the exact nodes of the last three interval "
           "starts, one node an interval: about half the cost, for smooth torques"),
    Scheme("rk4", "advance", 2.5e-4, 4, False,
           "RK4 on the whole tree, projected onto the closures after every step"),
)}
SCHEMES = tuple(SCHEME_TABLE)


def schemes_markdown() -> str:
    """The README's table of the integration schemes (generated from SCHEME_TABLE, tested)."""
    lines = ["| scheme | plant step when `substeps` is unset | friction refinement | what |",
             "|---|---|---|---|"]
    lines += [f"| `{s.name}` | {s.max_step * 1e3:g} ms | up to {s.friction_refine} | "
              f"{s.summary} |" for s in SCHEME_TABLE.values()]
    return "\n".join(lines) + "\n"


def make_plant(model: DeltaModel, friction: FrictionParameters, backend: str = "auto"
               ) -> tuple[object, str]:
    """The plant for ``backend`` and the name of the one used.

    Raises:
        KernelUnavailable: when ``native`` is asked for and cannot be had.

    """
    from ..exceptions import KernelUnavailable
    from ..serial import SerialModel, SerialPlant
    from .native import NativePlant

    if isinstance(model, SerialModel):
        if backend == "native":
            raise ParameterError("backend", backend, "auto or python for a serial arm")
        return SerialPlant(model, friction), "python"
    if backend in ("auto", "native"):
        try:
            return NativePlant(model, friction), "native"
        except KernelUnavailable:
            if backend == "native":
                raise
    return ClosedChainPlant(model, friction), "python"


@dataclass(frozen=True)
class SimulationSettings:
    """How a run is sampled, measured and guarded (Section 6 defaults).

    Attributes:
        duration: simulated time [s] (docs/reading-the-paper.md: 5 s).
        sample_period: T, the controller's period [s] (Section 6: 1 ms).
        scheme: how the plant is integrated over a sample: ``multirate`` (the default; the
            slow terms exact at three nodes per interval, the friction at every fine stage,
            the passive joints assembled on the closures; :mod:`.multirate`),
            ``multistep`` (the same with the slow terms extrapolated from the last three
            interval starts' exact nodes: one node an interval) or ``rk4`` (RK4 on the
            whole tree with a projection after every step; :mod:`.plant`). All converge to
            the same motion; halving ``substeps`` is the test (README; the declared table
            is :data:`SCHEME_TABLE`).
        substeps: multirate: intervals per sample, three node evaluations (the
            constrained dynamics' slow terms) each (multistep: one); rk4: steps per
            sample, each followed by the projection onto the closures.
            None: as many as keep the step at most 1 ms (multirate; 1 at T = 1 ms) or
            0.25 ms (rk4; 4 at T = 1 ms). Slower sampling does not coarsen the plant: at
            T = 5 ms the rk4 scheme with 4 steps breaks the 1e-8 m closure guard.
        friction_steps: multirate: fine RK4 steps on the reduced state per interval (4:
            250 us); an even number.
        friction_refine: rk4: a step whose rates touch the friction's sharp band is redone
            as this many steps (None: 4, 62.5 us); multirate: as up to this many, enough
            that each moves g5 w by about ``friction_resolution`` (None: 16, down to
            15.6 us). 1 turns the refinement off.
        friction_band: the band is |w| < friction_band / g5 (3: where tanh is 0.995).
        friction_resolution: multirate: a refined step moves g5 w by about this at most
            (0.5), within the cap ``friction_refine``.
        backend: ``auto`` (the compiled kernel when it can be built, else Python),
            ``native`` or ``python``; both run the same scheme.
        noise_variance: variance of the Gaussian noise on each measured angle [rad^2]
            (Section 6: 0.001; 0 for none).
        seed: seed of the noise generator.
        initial_theta: the robot's angles at t = 0, at rest [rad]; None for all zeros.
        closure_bound: stop when the residual before projection exceeds this [m].
        max_joint_angle: stop when any |theta_i| exceeds this (left the workspace) [rad].
        check_every: check the closed-form conditioning every this many samples.

    """

    duration: float = 5.0
    sample_period: float = 1e-3
    scheme: str = "multirate"
    substeps: int | None = None
    friction_steps: int = FRICTION_STEPS
    friction_refine: int | None = None
    friction_band: float = FRICTION_BAND
    friction_resolution: float = FRICTION_RESOLUTION
    backend: str = "auto"
    noise_variance: float = 1e-3
    seed: int = 0
    initial_theta: tuple[float, ...] | None = None
    closure_bound: float = 1e-8
    max_joint_angle: float = 1.5
    check_every: int = 20

    def __post_init__(self) -> None:
        for name in ("duration", "sample_period", "closure_bound", "max_joint_angle"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a positive finite number")
        if self.scheme not in SCHEMES:
            raise ParameterError("scheme", self.scheme, f"one of {SCHEMES}")
        for name in ("substeps", "friction_steps", "friction_refine", "check_every"):
            value = getattr(self, name)
            if value is None and name in ("substeps", "friction_refine"):
                continue
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ParameterError(name, value, "an integer >= 1")
        if self.friction_steps % 2:
            raise ParameterError("friction_steps", self.friction_steps,
                                 "an even number (the middle node splits each interval)")
        if not (math.isfinite(self.friction_resolution) and self.friction_resolution > 0):
            raise ParameterError("friction_resolution", self.friction_resolution,
                                 "a positive number")
        if not (math.isfinite(self.friction_band) and self.friction_band >= 0):
            raise ParameterError("friction_band", self.friction_band, "a non-negative number")
        if self.backend not in BACKENDS:
            raise ParameterError("backend", self.backend, f"one of {BACKENDS}")
        if not (math.isfinite(self.noise_variance) and self.noise_variance >= 0):
            raise ParameterError("noise_variance", self.noise_variance,
                                 "a non-negative variance in rad^2")
        if self.initial_theta is not None:
            object.__setattr__(self, "initial_theta",
                               tuple(float(x) for x in self.initial_theta))

    def integration(self, scheme: str | None = None) -> dict:
        """The scheme and step counts a run uses; None counts take the scheme's defaults.

        ``scheme`` overrides ``self.scheme`` (the simulator passes ``rk4`` for a plant that
        has only that scheme, such as the serial arm's).
        """
        declared = SCHEME_TABLE[scheme or self.scheme]
        # When substeps is None, the plant step is at most max_step, whatever the sampling.
        substeps = self.substeps or max(1, math.ceil(self.sample_period / declared.max_step
                                                     - 1e-9))
        return {"scheme": declared.name,
                "substeps": substeps,
                "friction_steps": self.friction_steps,
                "friction_refine": self.friction_refine or declared.friction_refine,
                "friction_band": self.friction_band,
                "friction_resolution": self.friction_resolution}

    @property
    def samples(self) -> int:
        """Number of control samples in the run."""
        return int(round(self.duration / self.sample_period))

    def times(self) -> np.ndarray:
        """Sample times t_k = k T [s]."""
        return np.arange(self.samples) * self.sample_period


def period_call(plant: object, settings: SimulationSettings
                ) -> tuple[Scheme, Callable, tuple, dict]:
    """How ``plant`` runs one period under ``settings``.

    Returns the scheme (``rk4`` for a plant with only ``advance``, such as MuJoCo's or the
    serial arm's), the bound period method, the step arguments that follow (q, v, tau,
    period) in every call, and the plan a run records.
    """
    scheme = SCHEME_TABLE[settings.scheme]
    if not hasattr(plant, scheme.method):
        scheme = SCHEME_TABLE["rk4"]
    plan = settings.integration(scheme.name)
    if scheme.method == "advance_multirate":
        steps = (plan["substeps"], plan["friction_steps"], plan["friction_refine"],
                 plan["friction_band"], plan["friction_resolution"], scheme.extrapolate)
    else:
        steps = (plan["substeps"], plan["friction_refine"], plan["friction_band"])
    return scheme, getattr(plant, scheme.method), steps, plan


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


def simulate(plant_model: DeltaModel, controller: Controller,
             trajectory: CartesianTrajectory | JointReference | None = None,
             settings: SimulationSettings | None = None,
             friction: FrictionParameters | None = None, known_inertia: np.ndarray | None = None,
             progress: bool = False, label: str | None = None,
             plant: object | None = None) -> SimulationResult:
    """Run ``controller`` on the exact ``plant_model`` with friction and noisy angles.

    Args:
        plant_model: the plant (the distributed model is the ground truth).
        controller: any :class:`Controller`; it only ever sees measured angles.
        trajectory: Cartesian path (default the paper's circle) or a precomputed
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
        TrajectoryError: before the run, when the reference leaves the workspace.
        SimulationError: when the run leaves the workspace, becomes non-finite or breaks
            the closure bound; its ``partial`` holds every sample logged until then.

    """
    settings = settings or SimulationSettings()
    n_joints = int(plant_model.known_inertia.shape[0])
    if friction is None:
        if n_joints != 3:
            raise ParameterError("friction", None, f"friction for the {n_joints} joints "
                                                   "(Table I describes the Delta's three)")
        friction = FrictionParameters()
    t = settings.times()
    if isinstance(trajectory, JointReference):
        ref = trajectory
        if len(ref.t) != len(t) or not np.allclose(ref.t, t, rtol=0, atol=1e-12):
            raise ParameterError("trajectory", "JointReference",
                                 f"a reference on this run's {len(t)} sample times")
    elif not hasattr(plant_model, "geometry"):
        raise ParameterError("trajectory", trajectory, "a JointReference for a robot "
                                                       "without Delta kinematics")
    else:
        ref = joint_reference(trajectory or Circle(), plant_model.geometry, t)
    if plant is None:
        plant, backend = make_plant(plant_model, friction, settings.backend)
    else:
        backend = type(plant).__name__
    # MuJoCo's plant and the serial arm's have one scheme of their own (``advance``).
    _, advance, steps, plan = period_call(plant, settings)
    inertia = np.diag(plant_model.known_inertia if known_inertia is None
                      else np.asarray(known_inertia, dtype=float))
    traj_info = (trajectory.describe() if isinstance(trajectory, CartesianTrajectory)
                 else Circle().describe() if trajectory is None else {"name": "joint_reference"})
    config = {
        "label": label or controller.name,
        "controller": controller.describe(),
        "settings": asdict(settings),
        "plant": {"source": plant_model.source,
                  "mass_model": getattr(plant_model, "mass_model", "urdf"),
                  "parameters": None if getattr(plant_model, "parameters", None) is None
                  else plant_model.parameters.as_dict()},
        "friction": friction.as_dict(),
        "trajectory": traj_info,
        "known_inertia_kg_m2": inertia.tolist(),
        "versions": versions(),
        "plant_backend": backend,
        # A plant with an integrator of its own (MuJoCo's) describes it; ours follow plan.
        "integration": (plant.integration_info() if hasattr(plant, "integration_info")
                        else plan),
    }
    out = SimulationResult.empty(len(t), config, n_joints)
    noise = (np.random.default_rng(settings.seed).normal(
        0.0, math.sqrt(settings.noise_variance), size=(len(t), n_joints))
        if settings.noise_variance > 0 else np.zeros((len(t), n_joints)))  # the same zeros
    period = settings.sample_period
    bar = Progress(label or controller.name, len(t), progress, unit="sample", fractions=(1.0,))
    shown = max(len(t) // 200, 1)  # the bar moves every half per cent, not every sample

    theta0 = (np.zeros(n_joints) if settings.initial_theta is None
              else np.asarray(settings.initial_theta, dtype=float))
    if theta0.shape != (n_joints,):
        raise ParameterError("initial_theta", settings.initial_theta, f"{n_joints} angles in rad")
    state = plant_model.full_state(theta0)
    q, v = state.q, state.v
    act = _index(plant_model.idx_act)
    residual = state.closure_residual
    platform = state.platform_position
    rcond_bound = 1.0 / SINGULARITY_CONDITION_BOUND
    geometry = getattr(plant_model, "geometry", None)
    controller.reset(period)

    def finish(n: int) -> SimulationResult:
        return _finish(out, n, t, ref, noise, inertia, friction)

    # The loop below runs once a sample, so what it reads is bound here: the per-sample
    # Python is as much as the plant's own work (README, "Speed").
    update = controller.update
    times = t.tolist()
    ref_theta, ref_theta_dot, ref_theta_ddot = ref.theta, ref.theta_dot, ref.theta_ddot
    logs = {name: getattr(out, name) for name in ("zeta_hat", "x1_hat", "x2_hat", "gain")}
    log_theta, log_theta_dot, log_theta_ddot = out.theta, out.theta_dot, out.theta_ddot
    log_tau, log_platform, log_residual = out.tau, out.platform, out.closure_residual
    closure_bound, max_angle = settings.closure_bound, settings.max_joint_angle
    check_every = settings.check_every
    k = logged = 0
    try:
        for k in range(len(t)):
            theta, theta_dot = q[act], v[act]
            tk = times[k]
            tau = np.asarray(update(tk, theta + noise[k], ref_theta[k], ref_theta_dot[k],
                                    ref_theta_ddot[k]), dtype=float)
            # A float sum of the torques is finite unless one is not (or they overflow,
            # which the exact test below tells apart): a twentieth of np.isfinite's cost.
            if tau.shape != (n_joints,) or not math.isfinite(sum(tau.tolist())):
                if tau.shape != (n_joints,) or not np.isfinite(tau).all():
                    raise SimulationError(tk, f"controller {controller.name!r} returned "
                                              f"torque {tau!r}; expected {n_joints} finite "
                                              "values")
            # Logged before the plant runs, so that no plant's work on its arguments can
            # reach the log. What is known before the run (times, references, noise) and what
            # follows from the logged rows (zeta) is filled for all samples at once by _finish.
            log_theta[k], log_theta_dot[k], log_tau[k] = theta, theta_dot, tau
            for name, value in controller.telemetry.items():
                column = logs.get(name)
                if column is not None:
                    column[k] = value
            log_platform[k] = platform
            log_residual[k] = residual
            step = advance(q, v, tau, period, *steps)
            log_theta_ddot[k] = step.a_start[act]
            logged = k + 1

            q, v, residual, platform = step.q, step.v, step.residual_before, step.platform
            theta_next = q[act]
            if residual > closure_bound:
                raise SimulationError(tk + period, f"closure residual {residual:.3g} m "
                                                   f"exceeds {closure_bound:.3g} m")
            if max(map(abs, theta_next.tolist())) > max_angle:
                raise SimulationError(tk + period, f"theta = {theta_next} rad left the "
                                                   f"workspace |theta_i| <= {max_angle} rad")
            if step.rcond < rcond_bound:  # NaN (Python plant) compares False
                raise SingularConfigurationError(theta_next, 1.0 / step.rcond,
                                                 SINGULARITY_CONDITION_BOUND,
                                                 "parallel (passive closure block)")
            if geometry is not None and k % check_every == 0:
                geometry.check_conditioning(theta_next, platform)
            if progress and ((k + 1) % shown == 0 or k + 1 == len(t)):
                bar.update(k + 1)
    except SimulationError as exc:
        exc.partial = finish(logged).truncated(logged, str(exc))
        raise
    except DeltaPinError as exc:
        raise SimulationError(t[k], f"{type(exc).__name__}: {exc}",
                              finish(logged).truncated(logged, str(exc))) from exc
    finally:
        bar.close()
    return finish(logged)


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
            noise: np.ndarray, inertia: np.ndarray, friction: FrictionParameters
            ) -> SimulationResult:
    """Fill the first ``n`` samples' columns that the loop does not write, in array calls.

    They are the sample times, the references, the measurements (the true angles plus the
    same noise the controller was given), the true zeta and the friction torque; each
    equals, to the bit, what the loop would have computed sample by sample.
    """
    out.t[:n] = t[:n]
    out.theta_ref[:n], out.theta_dot_ref[:n], out.platform_ref[:n] = (
        ref.theta[:n], ref.theta_dot[:n], ref.p[:n])
    out.theta_measured[:n] = out.theta[:n] + noise[:n]
    # Eq. (4) fixed (docs/reading-the-paper.md): zeta = I theta_ddot - tau.
    out.zeta[:n] = inertia * out.theta_ddot[:n] - out.tau[:n]
    out.friction[:n] = friction.torque(out.theta_dot[:n])
    return out
