"""Periodic excitation trajectories for identification: finite Fourier series per joint.

Each joint follows theta_i(t) = c_i + sum_k (a_ik sin(k w t) + b_ik cos(k w t)), w = 2 pi /
period (Swevers, Ganseman, Tukel, De Schutter and Van Brussel, IEEE Trans. Robotics and
Automation 13(5), 1997): periodic, so the log can be averaged over periods, and band-limited
to K harmonics, so the filters pass it. The first harmonic's coefficients are set by the
others so that the trajectory starts at rest (theta_dot(0) = theta_ddot(0) = 0), where the
simulated robot starts. The free coefficients minimise the condition number of the
column-scaled base regressor over one period, under the joints' position limits, the
motors' velocity and effort limits (with margins) and the closures (every sample must
assemble away from singularities). A design that leaves a limit is repaired by shrinking
its oscillation until it fits; the search is random restarts, then Nelder-Mead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize

from ..controllers.computed_torque import ComputedTorqueController
from ..exceptions import DeltaPinError, ParameterError
from ..robot.parameters import FrictionParameters
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import JointReference
from .base import BaseParameters
from .regressor import ClosedChainRegressor

#: Fractions of the URDF's velocity and effort limits a design may use, and the margin
#: kept from the position limits [rad].
VELOCITY_FRACTION = 0.8
EFFORT_FRACTION = 0.8
POSITION_MARGIN = 0.1
#: The cost of a design that cannot be evaluated (a sample off the closures).
INFEASIBLE = 1e6


@dataclass(frozen=True)
class ExcitationSettings:
    """The design problem.

    Attributes:
        period: the fundamental period [s].
        harmonics: K, harmonics per joint.
        samples: points per period at which the regressor is evaluated.
        restarts: random feasible designs tried before the local search.
        iterations: Nelder-Mead evaluations of the local search.
        amplitude: the random designs' typical position amplitude [rad].
        seed: the random generator's seed.

    """

    period: float = 2.0
    harmonics: int = 5
    samples: int = 60
    restarts: int = 12
    iterations: int = 300
    amplitude: float = 0.3
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and 0.05 <= self.period <= 600):
            raise ParameterError("period", self.period, "a period from 0.05 to 600 s")
        for name, lo in (("harmonics", 2), ("samples", 10), ("restarts", 1),
                         ("iterations", 0)):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= lo):
                raise ParameterError(name, value, f"an integer >= {lo}")
        if not (math.isfinite(self.amplitude) and self.amplitude > 0):
            raise ParameterError("amplitude", self.amplitude, "an amplitude > 0 [rad]")


@dataclass(frozen=True)
class FourierTrajectory:
    """theta_i(t) = centre_i + sum_k a_ik sin(k w t) + b_ik cos(k w t), k = 1..K."""

    centre: np.ndarray  # (3,) [rad]
    a: np.ndarray  # (3, K) [rad]
    b: np.ndarray  # (3, K) [rad]
    period: float  # [s]

    @classmethod
    def at_rest(cls, centre: np.ndarray, free_a: np.ndarray, free_b: np.ndarray,
                period: float) -> FourierTrajectory:
        """The trajectory with harmonics 2..K given and the first set to start at rest.

        sum_k k a_k = 0 (no velocity) and sum_k k^2 b_k = 0 (no acceleration) at t = 0.
        """
        k = np.arange(2, free_a.shape[1] + 2)
        a1 = -(free_a @ k)
        b1 = -(free_b @ k**2)
        return cls(np.asarray(centre, float), np.column_stack([a1, free_a]),
                   np.column_stack([b1, free_b]), float(period))

    def scaled(self, factor: float) -> FourierTrajectory:
        """The same shape with its oscillation times ``factor``."""
        return FourierTrajectory(self.centre, self.a * factor, self.b * factor, self.period)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """theta, theta_dot, theta_ddot at times ``t``, each (n, 3)."""
        t = np.asarray(t, dtype=float)
        w = 2 * np.pi / self.period
        k = np.arange(1, self.a.shape[1] + 1)
        phase = np.outer(t, k) * w  # (n, K)
        s, c = np.sin(phase), np.cos(phase)
        kw = k * w
        theta = self.centre + s @ self.a.T + c @ self.b.T
        theta_dot = c @ (self.a * kw).T - s @ (self.b * kw).T
        theta_ddot = -(s @ (self.a * kw**2).T + c @ (self.b * kw**2).T)
        return theta, theta_dot, theta_ddot

    def as_dict(self) -> dict:
        """Plain values (for the design's JSON)."""
        return {"period_s": self.period, "centre_rad": self.centre.tolist(),
                "a_rad": self.a.tolist(), "b_rad": self.b.tolist()}


@dataclass
class ExcitationDesign:
    """A designed excitation and what it achieves over one period."""

    trajectory: FourierTrajectory
    condition_number: float
    peak_velocity: np.ndarray  # [rad/s]
    peak_torque: np.ndarray  # [N m], the nominal model's
    position_range: np.ndarray  # (3, 2) [rad]
    limits: dict
    evaluations: int


class _Problem:
    """The design's cost and constraints for one model."""

    def __init__(self, regressor: ClosedChainRegressor, base: BaseParameters,
                 friction: FrictionParameters, settings: ExcitationSettings) -> None:
        self.regressor, self.base, self.settings = regressor, base, settings
        model = regressor.model
        tree = model.model
        idx = [tree.joints[tree.getJointId(n)].idx_q for n in model.actuated_names]
        # The URDF's limits, and the simulator's workspace bound |theta_i| <= 1.5 rad.
        bound = SimulationSettings().max_joint_angle
        self.lower = np.maximum(tree.lowerPositionLimit[idx], -bound) + POSITION_MARGIN
        self.upper = np.minimum(tree.upperPositionLimit[idx], bound) - POSITION_MARGIN
        self.velocity = tree.velocityLimit[idx] * VELOCITY_FRACTION
        self.effort = tree.effortLimit[idx] * EFFORT_FRACTION
        self.pi = regressor.parameters(friction)
        self.times = np.arange(settings.samples) * settings.period / settings.samples
        self.evaluations = 0

    def measure(self, traj: FourierTrajectory):
        """(condition number, worst limit ratio, peaks) of a design; None off the closures."""
        self.evaluations += 1
        theta, theta_dot, theta_ddot = traj.evaluate(self.times)
        ratio = max(np.max((theta - self.upper) / (self.upper - self.lower) + 1.0),
                    np.max((self.lower - theta) / (self.upper - self.lower) + 1.0))
        if ratio > 1.0:
            return None, ratio, None
        try:
            w = self.regressor.stack(theta, theta_dot, theta_ddot)
        except DeltaPinError:
            return None, np.inf, None
        tau = (w @ self.pi).reshape(-1, 3)
        peak_v = np.max(np.abs(theta_dot), axis=0)
        peak_t = np.max(np.abs(tau), axis=0)
        ratio = max(ratio, float(np.max(peak_v / self.velocity)),
                    float(np.max(peak_t / self.effort)))
        wb = self.base.columns(w)
        cond = float(np.linalg.cond(wb / np.linalg.norm(wb, axis=0)))
        return cond, ratio, (peak_v, peak_t, theta)

    def repaired(self, traj: FourierTrajectory) -> FourierTrajectory | None:
        """``traj``, or its oscillation shrunk until every limit holds (None if never)."""
        scale = 1.0
        for _ in range(30):
            cond, ratio, _ = self.measure(traj.scaled(scale))
            if cond is not None and ratio <= 1.0:
                return traj.scaled(scale)
            scale *= 0.7 if not np.isfinite(ratio) else min(0.95, 0.98 / max(ratio, 1.0))
        return None

    def grown(self, traj: FourierTrajectory, largest: float = 8.0) -> FourierTrajectory:
        """``traj`` with its oscillation grown (bisection) until a limit is reached.

        The torques' signal grows against the log's noise; the condition number hardly
        moves.
        """
        lo, hi = 1.0, largest
        if self._fits(traj.scaled(hi)):
            return traj.scaled(hi)
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self._fits(traj.scaled(mid)) else (lo, mid)
        return traj.scaled(lo)

    def _fits(self, traj: FourierTrajectory) -> bool:
        cond, ratio, _ = self.measure(traj)
        return cond is not None and ratio <= 1.0

    def cost(self, x: np.ndarray, centre: np.ndarray) -> float:
        traj = self.unpack(x, centre)
        cond, ratio, _ = self.measure(traj)
        if cond is None:
            return INFEASIBLE
        return math.log(cond) + (100.0 * (ratio - 1.0) if ratio > 1.0 else 0.0)

    def unpack(self, x: np.ndarray, centre: np.ndarray) -> FourierTrajectory:
        k = self.settings.harmonics - 1
        a, b = x[: 3 * k].reshape(3, k), x[3 * k:].reshape(3, k)
        return FourierTrajectory.at_rest(centre, a, b, self.settings.period)

    @staticmethod
    def pack(traj: FourierTrajectory) -> np.ndarray:
        return np.concatenate([traj.a[:, 1:].ravel(), traj.b[:, 1:].ravel()])


def design_excitation(regressor: ClosedChainRegressor, base: BaseParameters,
                      friction: FrictionParameters,
                      settings: ExcitationSettings | None = None,
                      centre: np.ndarray | None = None) -> ExcitationDesign:
    """The excitation of least base-regressor condition number within the limits.

    Args:
        regressor: the closed chain's regressor (its model gives the limits).
        base: the base parameters whose regressor is conditioned.
        friction: the nominal friction (for the torque limit).
        settings: see :class:`ExcitationSettings`.
        centre: the joints' mean angles [rad]; default the angles of the workspace's
            centre (the platform 0.38 m below the base for Table II, scaled with L_b).

    Raises:
        ParameterError: when no random design can be repaired into the limits.

    """
    settings = settings or ExcitationSettings()
    problem = _Problem(regressor, base, friction, settings)
    model = regressor.model
    if centre is None:
        depth = 0.38 * model.geometry.lower_arm_length / 0.435
        centre = model.inverse_kinematics([0.0, 0.0, -depth])
    centre = np.asarray(centre, dtype=float)
    rng = np.random.default_rng(settings.seed)
    k = np.arange(2, settings.harmonics + 1)
    best, best_cost = None, np.inf
    for _ in range(settings.restarts):
        spread = settings.amplitude / k  # higher harmonics smaller, as a smooth path
        free_a = rng.normal(size=(3, len(k))) * spread
        free_b = rng.normal(size=(3, len(k))) * spread / k
        traj = problem.repaired(FourierTrajectory.at_rest(centre, free_a, free_b,
                                                          settings.period))
        if traj is None:
            continue
        c = problem.cost(_Problem.pack(traj), centre)
        if c < best_cost:
            best, best_cost = traj, c
    if best is None:
        raise ParameterError("excitation", f"{settings.restarts} random designs",
                             "a design within the limits: fewer harmonics, a longer period "
                             "or a smaller amplitude")
    if settings.iterations:
        found = scipy.optimize.minimize(problem.cost, _Problem.pack(best), args=(centre,),
                                        method="Nelder-Mead",
                                        options={"maxfev": settings.iterations,
                                                 "xatol": 1e-6, "fatol": 1e-6})
        candidate = problem.unpack(found.x, centre)
        repaired = problem.repaired(candidate)
        if repaired is not None and problem.cost(_Problem.pack(repaired), centre) < best_cost:
            best = repaired
    best = problem.grown(best)
    cond, ratio, (peak_v, peak_t, theta) = problem.measure(best)
    return ExcitationDesign(
        trajectory=best, condition_number=cond, peak_velocity=peak_v, peak_torque=peak_t,
        position_range=np.column_stack([theta.min(axis=0), theta.max(axis=0)]),
        limits={"position_rad": np.column_stack([problem.lower, problem.upper]).tolist(),
                "velocity_rad_s": problem.velocity.tolist(),
                "effort_n_m": problem.effort.tolist(),
                "fractions": {"velocity": VELOCITY_FRACTION, "effort": EFFORT_FRACTION,
                              "position_margin_rad": POSITION_MARGIN}},
        evaluations=problem.evaluations)


def regressor_condition(regressor: ClosedChainRegressor, base: BaseParameters,
                        theta: np.ndarray, theta_dot: np.ndarray,
                        theta_ddot: np.ndarray) -> float:
    """The condition number of the column-scaled base regressor along a trajectory."""
    wb = base.columns(regressor.stack(theta, theta_dot, theta_ddot))
    return float(np.linalg.cond(wb / np.linalg.norm(wb, axis=0)))


def write_trajectory(traj: FourierTrajectory, duration: float, sample_period: float,
                     path) -> object:
    """The trajectory sampled over ``duration`` as a CSV joint log.

    Columns t, theta, theta_dot, theta_ddot (no torques): the reference a robot's
    controller is to follow.
    """
    import csv

    t = np.arange(int(round(duration / sample_period)) + 1) * sample_period
    theta, theta_dot, theta_ddot = traj.evaluate(t)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t"] + [f"{g}_{i}" for g in ("theta", "theta_dot", "theta_ddot")
                            for i in (1, 2, 3)])
        for k in range(len(t)):
            w.writerow([repr(float(t[k]))] + [repr(float(x)) for x in
                                              (*theta[k], *theta_dot[k], *theta_ddot[k])])
    return path


def simulate_excitation(traj: FourierTrajectory, plant, friction: FrictionParameters,
                        duration: float, noise_variance: float = 0.0, seed: int = 0,
                        sample_period: float = 1e-3, progress: bool = False):
    """Run the excitation on the exact ``plant``; return the SimulationResult.

    Under computed torque with the plant's own model (the best tracking), with measured
    angles of ``noise_variance`` [rad^2]; ``progress`` shows the run's bar.
    """
    settings = SimulationSettings(duration=duration, sample_period=sample_period,
                                  noise_variance=noise_variance, seed=seed,
                                  initial_theta=tuple(traj.evaluate([0.0])[0][0]))
    t = settings.times()
    theta, theta_dot, theta_ddot = traj.evaluate(t)
    zero = np.zeros_like(theta)
    reference = JointReference(t, zero, zero, zero, theta, theta_dot, theta_ddot)
    controller = ComputedTorqueController(plant.__class__(plant.urdf_text,
                                                          source=plant.source),
                                          friction)
    return simulate(plant, controller, reference, settings, friction, label="excitation",
                    progress=progress)
