"""A known robot's payload and friction from its log (``--parameters payload,friction``).

The full base-parameter fit (:mod:`.fit`) asks the log to excite all 48 base parameters;
a production log (a pick-and-place cycle under PD) does not, and the platform's mass
appears there only grouped with rod inertias. What a user of a known robot wants is
narrower: the payload it carries and its joints' friction, the rest of the robot kept at
its file's values. Then

    tau - tau_rigid(theta, theta_dot, theta_ddot) = m_payload y(theta, ...) + F(theta_dot) gamma,

with tau_rigid the known robot's reduced inverse dynamics M theta_ddot + C theta_dot + G
(served by the compiled kernel), y the torque one kilogram on the platform needs,
y = J^T (p_ddot - g) with p_ddot = J theta_ddot + J_dot theta_dot (virtual work of a point
mass that only translates: a Delta's platform keeps its orientation, so a payload's
centre and rotational inertia change no torque and are not identifiable), and F the
friction law's columns at its fixed shape (:class:`.regressor.FrictionShape`).

Every column and the torques go through the parallel filter (:mod:`.filtering`); samples
near a joint's Coulomb band are left out (friction turns over there within milliseconds,
faster than any filter that rejects the noise). The fit is Gautier's two-step weighted
least squares, and the covariance accounts for the residual's autocorrelation
(:mod:`.covariance`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.optimize

from ..exceptions import IdentificationError, ParameterError
from ..io.logs import JointLog
from ..kernel.reduced_terms import served_dynamics
from ..robot.convention import log_in_model_convention
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from .covariance import hac_covariance
from .filtering import FilterPlan, ParallelFilter, along_log
from .fit import HeldOutTorques, _friction_of, joint_weights
from .regressor import ClosedChainRegressor, FrictionShape

#: Two-sided 95% quantile of the normal distribution.
Z95 = 1.959963984540054


@dataclass(frozen=True)
class PayloadSettings:
    """How a known robot's payload and friction are fitted.

    Attributes:
        filtering: the zero-phase filtering and decimation (:class:`.ParallelFilter`).
        holdout: the fraction of the log, at its end, held out for cross-validation.
        bounded: payload and friction levels >= 0 (bounded least squares).
        coulomb_band: leave out samples whose filter window holds a joint inside its
            Coulomb band |rate| < 3 / gamma5.

    """

    filtering: ParallelFilter = field(default_factory=ParallelFilter)
    holdout: float = 0.2
    bounded: bool = False
    coulomb_band: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.holdout, int | float) and 0.0 <= self.holdout < 0.9):
            raise ParameterError("holdout", self.holdout, "a fraction from 0 to 0.9")


@dataclass(frozen=True)
class PayloadFit(HeldOutTorques):
    """The payload and friction a log shows, with what stands behind them (plots read it).

    ``names`` label the fitted unknowns in order: ``payload_mass`` [kg], then the friction
    columns (``coulomb.1`` [N m], ``viscous.1`` [N m s/rad], ``offset.1`` [N m], ...).
    """

    names: tuple[str, ...]
    estimate: np.ndarray
    covariance: np.ndarray  # autocorrelation-consistent (Newey-West)
    covariance_iid: np.ndarray  # the textbook one, for comparison
    lags: int
    friction: FrictionParameters
    offset: np.ndarray
    nominal_friction: FrictionParameters
    platform_mass: float  # the robot's own platform, without payload [kg]
    plan: FilterPlan
    sigma: np.ndarray  # per joint residual deviation of the unweighted fit [N m]
    t_fit: np.ndarray
    tau_fit: np.ndarray
    tau_model_fit: np.ndarray
    t_holdout: np.ndarray
    tau_holdout: np.ndarray
    tau_model_holdout: np.ndarray
    notes: tuple[str, ...]

    @property
    def payload_mass(self) -> float:
        """The payload on the platform [kg]."""
        return float(self.estimate[0])

    @property
    def std(self) -> np.ndarray:
        """Each unknown's standard deviation (autocorrelation-consistent)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    @property
    def std_iid(self) -> np.ndarray:
        """Each unknown's standard deviation as if the residual were white."""
        return np.sqrt(np.maximum(np.diag(self.covariance_iid), 0.0))

    def value(self, name: str) -> float:
        """One unknown's estimate by its name."""
        return float(self.estimate[self._index(name)])

    def interval(self, name: str) -> tuple[float, float]:
        """The 95% interval of one unknown (normal, autocorrelation-consistent)."""
        i = self._index(name)
        half = Z95 * self.std[i]
        return float(self.estimate[i] - half), float(self.estimate[i] + half)

    def _index(self, name: str) -> int:
        if name not in self.names:
            raise ParameterError("parameter", name, f"one of {', '.join(self.names)}")
        return self.names.index(name)



def payload_column(model: DeltaModel, theta: np.ndarray, theta_dot: np.ndarray,
                   theta_ddot: np.ndarray) -> np.ndarray:
    """The motor torques one kilogram on the platform needs, J^T (p_ddot - g) [N m/kg]."""
    geometry = model.geometry
    jac = geometry.jacobian(theta)
    p_ddot = jac @ theta_ddot + geometry.jacobian_drift(theta, theta_dot)
    gravity = np.asarray(model.model.gravity.linear, dtype=float)
    return jac.T @ (p_ddot - gravity)


def _columns(model: DeltaModel, regressor: ClosedChainRegressor, theta, theta_dot,
             theta_ddot, rows: np.ndarray, progress: bool) -> tuple[np.ndarray, np.ndarray]:
    """tau_rigid (n, 3) and the unknowns' columns (n, 3, 1 + friction) at ``rows``."""
    n = len(theta)
    rigid = np.zeros((n, 3))
    payload = np.zeros((n, 3))
    dynamics = served_dynamics(model)
    for k in along_log(rows, "identify: model along the log", progress):
        mass, coriolis, grav = dynamics.dynamics(theta[k], theta_dot[k])
        rigid[k] = mass @ theta_ddot[k] + coriolis + grav
        payload[k] = payload_column(model, theta[k], theta_dot[k], theta_ddot[k])
    friction = np.zeros((n, 3, len(regressor.friction_names)))
    friction[rows] = regressor.friction_columns(theta_dot[rows])
    return rigid, np.concatenate([payload[:, :, None], friction], axis=2)


def identify_payload(log: JointLog, model: DeltaModel, nominal_friction: FrictionParameters,
                     shape: FrictionShape | None = None,
                     settings: PayloadSettings | None = None,
                     progress: bool = False) -> PayloadFit:
    """Fit the payload on ``model``'s platform and its joints' friction to ``log``.

    Args:
        log: a checked joint log (t, theta, tau as a robot records them).
        model: the known robot, without the payload (its own payload, if any, is kept).
        nominal_friction: the friction believed before the fit (reported beside the fit).
        shape: the friction law's fixed shape (default: ``nominal_friction``'s).
        settings: see :class:`PayloadSettings`.
        progress: show progress on a terminal.

    Raises:
        IdentificationError: a log that does not move, is too short for its filter or
            leaves too few samples outside the Coulomb bands (each says what to do).

    """
    settings = settings or PayloadSettings()
    prep = _prepare(log, model, nominal_friction, shape, settings, progress)
    return _result(prep, _solve(prep, settings.bounded))


@dataclass(frozen=True)
class _Prepared:
    """A log made ready for the fit: filtered torques, columns, the samples used."""

    log: JointLog
    model: DeltaModel
    nominal_friction: FrictionParameters
    regressor: ClosedChainRegressor
    plan: FilterPlan
    tau: np.ndarray
    rigid: np.ndarray
    columns: np.ndarray
    names: tuple[str, ...]
    fit_idx: np.ndarray
    hold_idx: np.ndarray
    notes: tuple[str, ...]

    def columns_along(self, theta: np.ndarray, progress: bool = False) -> np.ndarray:
        """The unknowns' columns, filtered as the log's, along other angles (instruments)."""
        states = self.plan.states(theta)
        inner = np.arange(self.plan.edge, len(theta) - self.plan.edge)
        _, columns = _columns(self.model, self.regressor, *states, inner, progress)
        return self.plan.parallel(columns)


@dataclass(frozen=True)
class _Solution:
    estimate: np.ndarray
    covariance: np.ndarray
    covariance_iid: np.ndarray
    lags: int
    sigma: np.ndarray


def _prepare(log: JointLog, model: DeltaModel, nominal_friction: FrictionParameters,
             shape: FrictionShape | None, settings: PayloadSettings, progress: bool
             ) -> _Prepared:
    shape = shape or FrictionShape.of(nominal_friction)
    log = log_in_model_convention(log, model.joint_convention)
    regressor = ClosedChainRegressor(model, shape)
    plan = settings.filtering.plan(log.theta, log.dt)
    theta, theta_dot, theta_ddot = plan.states(log.theta)
    tau = plan.parallel(plan.aligned_torques(log.tau))
    inner = np.arange(plan.edge, len(theta) - plan.edge)
    rigid, columns = _columns(model, regressor, theta, theta_dot, theta_ddot, inner, progress)
    rigid, columns = plan.parallel(rigid), plan.parallel(columns)
    idx = plan.kept(len(theta))
    moving = len(idx)
    if settings.coulomb_band:
        idx = idx[plan.clear_of_coulomb(theta_dot, shape.gamma5)[idx]]
    names = ("payload_mass", *regressor.friction_names)
    if len(idx) < 3 * len(names):
        band = ", ".join(f"{3.0 / g:.3g}" for g in shape.gamma5)
        raise IdentificationError(
            f"{len(idx)} of the log's {moving} decimated samples are clear of the joints' "
            f"Coulomb bands (|rate| < {band} rad/s), too few for {len(names)} unknowns; a "
            "longer log, or a motion with fewer stops (delta-pin excite)")
    n_fit = int(round(len(idx) * (1.0 - settings.holdout)))
    notes = (plan.describe(),
             f"{n_fit} samples fitted, {len(idx) - n_fit} held out; {moving - len(idx)} "
             f"of {moving} left out near a joint's Coulomb band",
             "kept at the robot's values: every body's inertia, the platform's own mass "
             f"({model_platform_mass(model):.6g} kg), the armature")
    return _Prepared(log, model, nominal_friction, regressor, plan, tau, rigid, columns,
                     names, idx[:n_fit], idx[n_fit:], notes)


def _solve(prep: _Prepared, bounded: bool = False,
           instruments: np.ndarray | None = None) -> _Solution:
    """Two-step weighted least squares, or instrumental variables with ``instruments``."""
    names, rows = prep.names, prep.fit_idx
    a = prep.columns[rows].reshape(-1, len(names))
    y = (prep.tau[rows] - prep.rigid[rows]).reshape(-1)
    sigma, weights = joint_weights(a, y, len(names), float(np.max(np.abs(y))))
    aw, yw = a * weights[:, None], y * weights
    if instruments is not None:
        zw = instruments[rows].reshape(-1, len(names)) * weights[:, None]
        x = np.linalg.solve(zw.T @ aw, zw.T @ yw)  # IDIM-IV: (Z^T W) x = Z^T y
    elif bounded:
        lower = np.where([n == "payload_mass" or n.split(".")[0] in ("coulomb", "viscous")
                          for n in names], 0.0, -np.inf)
        x = scipy.optimize.lsq_linear(aw, yw, bounds=(lower, np.inf)).x
    else:
        x = np.linalg.lstsq(aw, yw, rcond=None)[0]
    residual = yw - aw @ x
    dof = max(len(yw) - len(names), 1)
    unit = float(residual @ residual / dof)
    if instruments is None:
        cov_iid = np.linalg.pinv(aw.T @ aw) * unit
        cov, lags = hac_covariance(aw, residual, 3)
    else:
        bread = np.linalg.inv(zw.T @ aw)
        cov_iid = bread @ (zw.T @ zw) @ bread.T * unit
        cov, lags = hac_covariance(aw, residual, 3, instruments=zw)
    return _Solution(x, cov, cov_iid, lags, sigma)


def _result(prep: _Prepared, solution: _Solution, extra: tuple[str, ...] = ()) -> PayloadFit:
    x = solution.estimate
    friction, offset = _friction(prep.regressor, prep.names, x, prep.nominal_friction)
    notes = (*prep.notes, *extra,
             f"covariance: Newey-West over {solution.lags} lags (the residual's "
             "autocorrelation); the textbook one beside it in summary.json")

    def predict(rows: np.ndarray) -> np.ndarray:
        return prep.rigid[rows] + prep.columns[rows] @ x

    t = prep.log.t
    return PayloadFit(
        names=prep.names, estimate=x, covariance=solution.covariance,
        covariance_iid=solution.covariance_iid, lags=solution.lags, friction=friction,
        offset=offset, nominal_friction=prep.nominal_friction,
        platform_mass=model_platform_mass(prep.model), plan=prep.plan, sigma=solution.sigma,
        t_fit=t[prep.fit_idx], tau_fit=prep.tau[prep.fit_idx],
        tau_model_fit=predict(prep.fit_idx), t_holdout=t[prep.hold_idx],
        tau_holdout=prep.tau[prep.hold_idx], tau_model_holdout=predict(prep.hold_idx),
        notes=notes)


#: How the known-robot fit solves, by ``--method``'s name, with what each means.
PAYLOAD_METHODS = {
    "wls": "weighted least squares on Gautier's filtered columns (the default: it needs "
           "the log alone)",
    "iv": "instrumental variables (IDIM-IV, Janot, Vandanjon and Gautier 2014): instruments "
          "from the identified robot simulated in the log's closed loop, iterated; needs "
          "that loop (--loop STUDY.toml --controller LABEL)",
}


class ClosedLoop(Protocol):
    """The log's closed loop (its controller and reference) run on a candidate robot.

    Called with a payload [kg] and a friction law, it returns the noise-free log of the
    known robot carrying that payload, sampled at the measured log's instants.
    """

    def __call__(self, payload_mass: float, friction: FrictionParameters) -> JointLog: ...


#: IDIM-IV stops when no unknown moves by more than this fraction of its deviation.
IV_TOLERANCE = 1e-3
#: ... or after this many simulations of the closed loop.
IV_ITERATIONS = 6


def identify_payload_iv(log: JointLog, model: DeltaModel, nominal_friction: FrictionParameters,
                        closed_loop: ClosedLoop, shape: FrictionShape | None = None,
                        settings: PayloadSettings | None = None,
                        iterations: int = IV_ITERATIONS, progress: bool = False) -> PayloadFit:
    """The payload and friction by instrumental variables (IDIM-IV).

    Janot, Vandanjon and Gautier, "A generic instrumental variable approach for industrial
    robot identification", IEEE TCST 22(1), 2014: the instruments are the same columns
    built on the angles of the identified model simulated in the log's closed loop, so
    they carry none of the encoder's noise; the estimate is iterated (a new simulation
    with each new estimate) until it stops moving. The start is the weighted least-squares
    fit. Noise in the angles biases least squares (errors in variables: the columns carry
    the noise the fit then explains away); the instruments do not correlate with it.

    Raises:
        IdentificationError: as :func:`identify_payload`, or when the loop's simulation
            does not cover the log's instants.

    """
    settings = settings or PayloadSettings()
    prep = _prepare(log, model, nominal_friction, shape, settings, progress)
    solution = _solve(prep)
    steps = 0
    for step in range(1, iterations + 1):
        steps = step
        fit = _result(prep, solution)
        simulated = closed_loop(fit.payload_mass, fit.friction)
        if simulated.theta.shape != prep.log.theta.shape:
            raise IdentificationError(
                f"the closed loop's simulation has {len(simulated.theta)} samples, the log "
                f"{len(prep.log.theta)}: it must be sampled at the log's instants")
        instruments = prep.columns_along(simulated.theta)
        new = _solve(prep, instruments=instruments)
        moved = np.abs(new.estimate - solution.estimate) / np.maximum(
            np.sqrt(np.diag(new.covariance)), 1e-300)
        solution = new
        if np.all(moved < IV_TOLERANCE):
            break
    return _result(prep, solution, (f"instrumental variables (IDIM-IV): {steps} simulations "
                                    "of the closed loop with the identified robot",))


def model_platform_mass(model: DeltaModel) -> float:
    """The platform's mass in ``model``, its own payload included [kg]."""
    params = model.parameters
    if params is not None:
        return float(params.moving_platform_mass)
    regressor = ClosedChainRegressor(model)
    return float(regressor.parameters()[regressor.names.index("platform.m")])


def _friction(regressor: ClosedChainRegressor, names: tuple[str, ...], x: np.ndarray,
              nominal: FrictionParameters) -> tuple[FrictionParameters, np.ndarray]:
    """The friction law and offsets of the fitted unknowns (the base fit's reading of them)."""
    pi = regressor.parameters(nominal)
    for name, value in zip(names, x, strict=True):
        if name in regressor.friction_names:
            pi[regressor.names.index(name)] = value
    return _friction_of(regressor, pi, nominal)


#: The parallel cut-offs, relative to the rule's, the report refits at.
SENSITIVITY_FACTORS = (0.5, 0.7, 1.4)


@dataclass(frozen=True)
class CutoffPoint:
    """The fit at one parallel cut-off (the angles' at the filter's angle_factor x it)."""

    cutoff_hz: float
    payload_mass: float
    payload_std: float
    coulomb: tuple[float, ...]
    viscous: tuple[float, ...]


def cutoff_sensitivity(log: JointLog, model: DeltaModel, nominal_friction: FrictionParameters,
                       fit: PayloadFit, shape: FrictionShape | None = None,
                       settings: PayloadSettings | None = None,
                       factors: tuple[float, ...] = SENSITIVITY_FACTORS,
                       progress: bool = False) -> list[CutoffPoint]:
    """``fit`` refitted at its cut-off times each of ``factors`` (the fit itself included).

    A cut-off the log cannot take (above 0.4 of its sampling rate, or leaving too few
    samples) is left out of the sweep.
    """
    from dataclasses import replace

    settings = settings or PayloadSettings()
    points = [_point(fit)]
    for factor in factors:
        cutoff = factor * fit.plan.cutoff_hz
        filtering = replace(settings.filtering, cutoff_hz=cutoff, angle_cutoff_hz=None)
        try:
            other = identify_payload(log, model, nominal_friction, shape,
                                     replace(settings, filtering=filtering), progress)
        except (IdentificationError, ParameterError):
            continue
        points.append(_point(other))
    return sorted(points, key=lambda p: p.cutoff_hz)


def _point(fit: PayloadFit) -> CutoffPoint:
    return CutoffPoint(fit.plan.cutoff_hz, fit.payload_mass, float(fit.std[0]),
                       fit.friction.gamma4, fit.friction.gamma6)
