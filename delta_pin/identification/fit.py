"""Identification from a log: weighted least squares on the base parameters.

The log's rates and accelerations are the validator's (its log columns, or its centred
Savitzky-Golay differentiator), and when they are differentiated the torques go through
the same filter, so the two sides of tau = W pi carry the same bandwidth and no phase lag.
The samples near the ends, where the filter's window is cut, are dropped, and the rest are
split into a fitting part and a held-out tail.

The fit is Gautier's: ordinary least squares on the base regressor, each joint's residual
deviation sigma_j from it, then least squares with every row of joint j divided by sigma_j.
The parameters' covariance is (W^T W)^-1 of the weighted system (unit residual variance by
construction), so each base parameter has a standard deviation and a relative one. A base
parameter whose relative deviation exceeds ``max_relative_std`` is not identified by the
log: the fit refuses (naming them) unless they are to be kept at their nominal values,
in which case their columns are moved to the known side and the others refitted.
With ``bounded`` the fit is bounded least squares (``scipy.optimize.lsq_linear``): the base
parameters that are a single mass, armature or friction level stay non-negative.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..analysis.differentiation import SavitzkyGolay
from ..exceptions import IdentificationError, ParameterError
from ..io.logs import JointLog
from ..robot.convention import log_in_model_convention
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from .base import BaseParameters, base_parameters
from .filtering import ParallelFilter, along_log
from .regressor import ClosedChainRegressor, FrictionShape

#: A torque within this fraction of the motor's limit, flat over SATURATED_SAMPLES samples
#: in a row, is a saturated drive: the log does not show the torque the motor wanted.
SATURATION_FRACTION = 1e-6
SATURATED_SAMPLES = 5
#: A friction level this far below zero is round-off of a bound, not a negative level.
ROUND_OFF_LEVEL = 1e-12
#: Random states for the base parameters' structure.
STRUCTURE_SAMPLES = 120
#: A base parameter is significant at the value whose column, in general motion, carries
#: this fraction of the log's torque RMS. Its relative standard deviation is taken against
#: the larger of its estimate and that value, so a parameter that is (near) zero is judged
#: by what it could change in the torques, not divided by zero.
SIGNIFICANCE = 0.01
#: A singular value of the column-scaled regressor below this fraction of the largest is a
#: direction the log does not excite.
UNEXCITED = 1e-8


#: How the base-parameter fit solves, by the name ``--method`` takes, with what it means.
METHODS = {
    "wls": "Gautier's two-step weighted least squares on the base parameters",
    "consistent": "the same residual over the full parameters with every body's "
                  "pseudo-inertia positive semidefinite and friction, armature >= 0 "
                  "(Wensing, Kim and Slotine 2018; cvxpy: the consistent extra)",
}


@dataclass(frozen=True)
class IdentificationSettings:
    """How a log is fitted.

    Attributes:
        decimate: use every n-th sample (the regressor costs about 0.4 ms a sample).
        holdout: the fraction of the log, at its end, held out for cross-validation.
        max_relative_std: the largest relative standard deviation of an identified base
            parameter.
        keep_nominal: keep poorly identified base parameters at their nominal values
            (reported as such) instead of refusing the log.
        bounded: bounded least squares (single masses, armatures, friction levels >= 0).
        differentiator: for rates and accelerations the log does not carry, when
            ``filtering`` is None (the validator's centred Savitzky-Golay filter).
        differentiated_band: when the rates are differentiated, leave out the samples
            near a joint's Coulomb band (see :func:`_away_from_coulomb`).
        method: a name of :data:`METHODS`; ``consistent`` also never refuses a log for
            poorly identified base parameters (physics and the nominal values settle
            them), and its standard deviations are the least-squares fit's.
        filtering: Gautier's zero-phase and parallel filtering with decimation
            (:mod:`.filtering`; its decimation replaces ``decimate``), for rates the log
            does not carry; None (the default here) for the Savitzky-Golay
            differentiator. On a 20 s excitation at 1e-8 rad^2 the parallel filter's
            Coulomb-band exclusion and decimation leave 158 samples for 48 base
            parameters (45 then undetermined) where the Savitzky-Golay path keeps 1890
            (11): the known-robot fit (:mod:`.payload`) is where it is the default.

    """

    decimate: int = 5
    holdout: float = 0.2
    max_relative_std: float = 0.1
    keep_nominal: bool = False
    bounded: bool = False
    differentiator: SavitzkyGolay = field(default_factory=SavitzkyGolay)
    differentiated_band: bool = True
    filtering: ParallelFilter | None = None
    method: str = "wls"

    def __post_init__(self) -> None:
        if not (isinstance(self.decimate, int) and self.decimate >= 1):
            raise ParameterError("decimate", self.decimate, "an integer >= 1")
        if not 0.0 <= self.holdout < 0.9:
            raise ParameterError("holdout", self.holdout, "a fraction from 0 to 0.9")
        if not self.max_relative_std > 0:
            raise ParameterError("max_relative_std", self.max_relative_std, "a number > 0")
        if self.method not in METHODS:
            raise ParameterError("method", self.method, f"one of {', '.join(METHODS)}")


class HeldOutTorques:
    """A fit's torques on its fitted and held-out samples, and their errors.

    For a dataclass with ``tau_fit``, ``tau_model_fit``, ``tau_holdout`` and
    ``tau_model_holdout`` ((n, 3) each, [N m]); the residual figure reads the same fields.
    """

    def rms(self, part: str = "holdout") -> np.ndarray:
        """Torque RMS error per joint on the ``fit`` or ``holdout`` part [N m]."""
        tau = getattr(self, f"tau_{part}")
        model = getattr(self, f"tau_model_{part}")
        return np.sqrt(np.mean((tau - model) ** 2, axis=0)) if len(tau) else np.full(3, np.nan)


def joint_weights(a: np.ndarray, rhs: np.ndarray, unknowns: int, scale: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Gautier's weighting: each joint's residual deviation from an unweighted fit.

    ``a`` and ``rhs`` are the stacked system (three rows a sample), ``unknowns`` its number
    of columns and ``scale`` the torques' size, below 1e-15 of which no deviation falls.
    Returns the deviations (3,) [N m] and the weight of every row.
    """
    first = np.linalg.lstsq(a, rhs, rcond=None)[0]
    resid = (rhs - a @ first).reshape(-1, 3)
    sigma = np.sqrt(np.sum(resid**2, axis=0) / max(len(resid) - unknowns / 3, 1))
    sigma = np.maximum(sigma, 1e-15 * max(1.0, scale))
    return sigma, np.tile(1.0 / sigma, len(resid))


@dataclass
class IdentificationResult(HeldOutTorques):
    """The fitted base parameters, with what stands behind them (plots read it)."""

    base: BaseParameters
    estimate: np.ndarray  # base parameters, identified or kept nominal
    std: np.ndarray  # their standard deviations (0 where kept nominal)
    covariance: np.ndarray  # (r, r), zero rows and columns where kept nominal
    nominal: np.ndarray  # the nominal model's base parameters
    significance: np.ndarray  # each base parameter's significant size (SIGNIFICANCE)
    kept_nominal: tuple[int, ...]
    parameters: np.ndarray  # a full physical parameter vector with these base parameters
    names: tuple[str, ...]
    friction: FrictionParameters
    offset: np.ndarray
    t_fit: np.ndarray
    tau_fit: np.ndarray
    tau_model_fit: np.ndarray
    t_holdout: np.ndarray
    tau_holdout: np.ndarray
    tau_model_holdout: np.ndarray
    condition_number: float
    sigma: np.ndarray  # per joint residual deviation of the first (unweighted) fit [N m]
    notes: list[str]

    @property
    def relative_std(self) -> np.ndarray:
        """The standard deviation over max(|estimate|, its significant size), per base parameter."""
        return self.std / np.maximum(np.abs(self.estimate), self.significance)

    def change_of(self, name: str) -> tuple[float, float]:
        """The change of one physical parameter that best explains the base parameters.

        From its nominal value, with its standard deviation.

        Generalised least squares over the identified base parameters: each base parameter
        holding ``name`` with coefficient c moved by c x; x = c' C^-1 d / c' C^-1 c, with
        d the base parameters' change and C their covariance. Meaningful when the robot
        differs from the nominal mainly in that parameter (a payload on the platform:
        ``platform.m``).
        """
        if name not in self.names:
            raise ParameterError("parameter", name, f"one of the regressor's: "
                                                    f"{', '.join(self.names[:4])}, ...")
        c = self.base.matrix[:, self.names.index(name)]
        free = [b for b in range(self.base.rank)
                if b not in self.kept_nominal and abs(c[b]) > 0]
        if not free:
            raise ParameterError("parameter", name, "a parameter in an identified base "
                                                    "parameter")
        cf, d = c[free], (self.estimate - self.nominal)[free]
        inv = np.linalg.pinv(self.covariance[np.ix_(free, free)])
        info = float(cf @ inv @ cf)
        return float(cf @ inv @ d) / info, 1.0 / np.sqrt(info)



def saturated_joints(log: JointLog, limits: np.ndarray) -> list[tuple[int, float]]:
    """Joints whose torque sits flat at its limit, with the time it starts [s]."""
    out = []
    for j in range(log.tau.shape[1]):
        at_limit = np.abs(np.abs(log.tau[:, j]) - limits[j]) <= SATURATION_FRACTION * limits[j]
        run = np.convolve(at_limit.astype(int), np.ones(SATURATED_SAMPLES, dtype=int), "valid")
        hits = np.flatnonzero(run == SATURATED_SAMPLES)
        if len(hits):
            out.append((j, float(log.t[hits[0]])))
    return out


def _signals(log: JointLog, settings: IdentificationSettings, regressor: ClosedChainRegressor
             ) -> tuple[np.ndarray, ...]:
    """The samples a fit uses, filtered alike, and notes.

    t, theta, theta_dot, theta_ddot, tau with matched filtering, ends trimmed, and the
    friction columns at every kept sample.

    The friction columns are filtered like the torques: the Coulomb term's tanh is sharp,
    and a torque step smoothed on one side only would leave a residual of its height.
    """
    sg = settings.differentiator
    dt = log.dt
    if log.theta_dot is not None and log.theta_ddot is not None:
        return (log.t, log.theta, log.theta_dot, log.theta_ddot, log.tau,
                regressor.friction_columns(log.theta_dot),
                ["rates and accelerations: the log's own; torques unfiltered"])
    theta = sg.derivative(log.theta, dt, 0)
    theta_dot = sg.derivative(log.theta, dt, 1)
    theta_ddot = sg.derivative(log.theta, dt, 2)
    # The torques (and the friction columns) through the kernel the acceleration estimate
    # applies to the true acceleration: both sides of tau = W pi filtered alike.
    tau = sg.smooth_matched(log.tau, 2)
    friction = sg.smooth_matched(regressor.friction_columns(theta_dot), 2)
    half = sg.window // 2
    keep = slice(half, len(log.t) - half)
    note = (f"rates and accelerations by a centred Savitzky-Golay filter ({sg.window} "
            f"samples, degree {sg.order}; {sg.bandwidth_hz(dt, 2):.3g} Hz on "
            "accelerations), torques and friction columns smoothed by the kernel it applies "
            f"to accelerations; {half} samples dropped at each end")
    return (log.t[keep], theta[keep], theta_dot[keep], theta_ddot[keep], tau[keep],
            friction[keep], [note])


def _parallel_signals(log: JointLog, settings: IdentificationSettings,
                      regressor: ClosedChainRegressor, progress: bool
                      ) -> tuple[np.ndarray, ...]:
    """The log through the parallel filter (:mod:`.filtering`).

    The filter's plan, the torques and every regressor row filtered, the samples clear of
    the Coulomb bands, and the note that says how.
    """
    plan = settings.filtering.plan(log.theta, log.dt)
    theta, theta_dot, theta_ddot = plan.states(log.theta)
    tau = plan.parallel(plan.aligned_torques(log.tau))
    rows = np.zeros((len(theta), 3, regressor.n_parameters))
    inner = np.arange(plan.edge, len(theta) - plan.edge)
    for k in along_log(inner, "identify: regressor along the log", progress):
        rows[k] = regressor.rows(theta[k], theta_dot[k], theta_ddot[k])
    rows = plan.parallel(rows)
    clear = plan.clear_of_coulomb(theta_dot, regressor.shape.gamma5)
    return plan, tau, rows, clear, [plan.describe()]


def _away_from_coulomb(theta_dot: np.ndarray, shape: FrictionShape,
                       settings: IdentificationSettings) -> np.ndarray:
    """Samples whose filter window holds no joint inside its Coulomb band.

    Inside the band |w| < 3 / gamma5 the friction torque turns over in milliseconds and the
    acceleration jumps with it; a differentiating filter and a smoothing one (the torques')
    do not pass such a jump alike, so the samples around it do not fit the model.
    """
    inside = np.any(np.abs(theta_dot) * np.asarray(shape.gamma5) < 3.0, axis=1)
    half = settings.differentiator.window // 2
    near = np.convolve(inside.astype(int), np.ones(2 * half + 1, dtype=int), "same") > 0
    return ~near


def structure(regressor: ClosedChainRegressor, seed: int = 0) -> BaseParameters:
    """The base parameters of ``regressor``'s model, from random reachable states."""
    from ..robot.model_check import random_states

    rng = np.random.default_rng(seed)
    states = random_states(regressor.model.geometry, STRUCTURE_SAMPLES, rng)
    theta = np.array([s[0] for s in states])
    w = regressor.stack(theta, rng.normal(0, 2.0, theta.shape), rng.normal(0, 20.0, theta.shape))
    return base_parameters(w, regressor.names)


def _nonnegative(base: BaseParameters) -> np.ndarray:
    """Base parameters that are one mass, armature or friction level alone."""
    k = base.matrix
    out = np.zeros(base.rank, dtype=bool)
    for b in range(base.rank):
        members = np.flatnonzero(np.abs(k[b]) > 0)
        if len(members) == 1:
            name = base.names[members[0]]
            out[b] = name.endswith(".m") or name.split(".")[0] in ("armature", "coulomb",
                                                                    "viscous")
    return out


def identify(log: JointLog, model: DeltaModel, nominal_friction: FrictionParameters,
             shape: FrictionShape | None = None,
             settings: IdentificationSettings | None = None,
             base: BaseParameters | None = None,
             progress: bool = False) -> IdentificationResult:
    """Fit ``model``'s base parameters (and the friction levels) to ``log``.

    Args:
        log: a checked joint log (theta, tau; rates and accelerations if it has them).
        model: the DeltaModel whose structure is fitted; its own parameters are the nominal.
        nominal_friction: the friction believed before the fit (the nominal levels).
        shape: the friction law's fixed shape (default: ``nominal_friction``'s).
        settings: see :class:`IdentificationSettings`.
        base: the base parameters' structure (default: computed from random states).
        progress: show the regressor's progress along the log on a terminal.

    Raises:
        IdentificationError: a saturated log, or base parameters the log does not identify
            (named, with their relative standard deviations).

    """
    settings = settings or IdentificationSettings()
    shape = shape or FrictionShape.of(nominal_friction)
    log = log_in_model_convention(log, model.joint_convention)  # a robot's own angles
    regressor = ClosedChainRegressor(model, shape)
    limits = np.array([_effort_limit(model, name) for name in model.actuated_names])
    saturated = saturated_joints(log, limits)
    if saturated:
        j, when = saturated[0]
        raise IdentificationError(f"the torque of joint {j + 1} sits at its limit "
                                  f"{limits[j]:g} N m from t = {when:.6g} s: a saturated drive "
                                  "logs the limit, not the torque the dynamics needed; use a "
                                  "log (or an excitation) within the limits")
    parallel = settings.filtering is not None and log.theta_ddot is None
    if parallel:
        plan, tau, filtered_rows, clear, notes = _parallel_signals(log, settings, regressor,
                                                                   progress)
        t = log.t
        idx = plan.kept(len(t))
        moving = len(idx)
        if settings.differentiated_band:
            idx = idx[clear[idx]]
    else:
        t, theta, theta_dot, theta_ddot, tau, friction_block, notes = _signals(
            log, settings, regressor)
        idx = np.arange(0, len(t), settings.decimate)
        moving = len(idx)
        if settings.differentiated_band and log.theta_ddot is None:
            idx = idx[_away_from_coulomb(theta_dot, shape, settings)[idx]]
    n_fit = int(round(len(idx) * (1.0 - settings.holdout)))
    fit_idx, hold_idx = idx[:n_fit], idx[n_fit:]
    if base is None:
        base = structure(regressor)
    if len(fit_idx) < base.rank:
        band = ", ".join(f"{3.0 / g:.3g}" for g in np.asarray(shape.gamma5))
        why = (f"; {moving - len(idx)} of {moving} samples have a joint slower than its "
               f"Coulomb band (|rate| < {band} rad/s), where the fit cannot follow friction "
               "turning over: does the robot move? (an excitation: delta-pin excite)"
               if len(idx) < moving else "")
        raise IdentificationError(f"the log gives {len(fit_idx)} samples to fit "
                                  f"{base.rank} base parameters; it needs at least "
                                  f"{base.rank} (a longer log, or --decimate 1)"
                                  f"{why}")
    def stacked(rows: np.ndarray) -> np.ndarray:
        if parallel:
            return filtered_rows[rows].reshape(-1, regressor.n_parameters)
        w_rows = regressor.stack(theta[rows], theta_dot[rows], theta_ddot[rows])
        w_rows[:, regressor.friction_slice] = friction_block[rows].reshape(
            -1, friction_block.shape[2])
        return w_rows

    w_full = stacked(fit_idx)
    w = base.columns(w_full)
    y = tau[fit_idx].reshape(-1)
    nominal_pi = regressor.parameters(nominal_friction)
    nominal_b = base.of(nominal_pi)

    tau_rms = float(np.sqrt(np.mean(tau**2)))
    column_rms = (base.column_rms if base.column_rms is not None
                  else np.sqrt(np.mean(w**2, axis=0)))
    floor = SIGNIFICANCE * tau_rms / np.maximum(column_rms, 1e-300)
    kept: list[int] = []
    while True:
        free = [b for b in range(base.rank) if b not in kept]
        known = w[:, kept] @ nominal_b[kept] if kept else np.zeros_like(y)
        a, rhs = w[:, free], y - known
        sigma, weights = joint_weights(a, rhs, len(free), float(np.max(np.abs(y))))
        aw, rw = a * weights[:, None], rhs * weights
        if settings.bounded:
            lower = np.where(_nonnegative(base)[free], 0.0, -np.inf)
            solution = scipy.optimize.lsq_linear(aw, rw, bounds=(lower, np.inf),
                                                 lsmr_tol="auto").x
        else:
            solution = np.linalg.lstsq(aw, rw, rcond=None)[0]
        dof = max(len(rw) - len(free), 1)
        unit = float(np.sum((rw - aw @ solution) ** 2) / dof)
        # The covariance through the SVD of the column-scaled system, so that a direction
        # the log does not excite (a singular value at round-off) shows as undetermined
        # instead of being hidden by a pseudo-inverse.
        scale = np.maximum(np.linalg.norm(aw, axis=0), 1e-300)
        _, sv, vt = np.linalg.svd(aw / scale, full_matrices=False)
        flat = sv < UNEXCITED * sv[0]
        cov = (vt.T / np.maximum(sv, UNEXCITED * sv[0]) ** 2) @ vt * unit
        cov /= np.outer(scale, scale)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        rel = std / np.maximum(np.abs(solution), floor[free])
        if np.any(flat):  # parameters in the unexcited directions are not determined
            rel[np.max(np.abs(vt[flat]), axis=0) > 0.1] = np.inf
        poor = [free[i] for i in np.flatnonzero(rel > settings.max_relative_std)]
        if not poor:
            break
        if not (settings.keep_nominal or settings.method == "consistent"):
            listed = ", ".join(f"{base.label(b)} ({_percent(rel[free.index(b)])})"
                               for b in poor)
            raise IdentificationError(
                f"the log does not identify {len(poor)} of the {base.rank} base parameters "
                f"to {settings.max_relative_std:.0%} (relative standard deviation): "
                f"{listed}; excite them (delta-pin excite), use a longer log, keep them "
                "at their nominal values (--keep-nominal), or, for a robot whose masses "
                "are known, fit its payload and friction alone (--parameters "
                "payload,friction)")
        kept += poor
    estimate = nominal_b.copy()
    estimate[free] = solution
    stds = np.zeros(base.rank)
    stds[free] = std
    covariance = np.zeros((base.rank, base.rank))
    covariance[np.ix_(free, free)] = cov
    if kept:
        notes.append(f"{len(kept)} base parameters kept at their nominal values (relative "
                     f"standard deviation above {settings.max_relative_std:.0%}): "
                     + ", ".join(base.label(b) for b in kept))

    k = base.matrix
    if settings.method == "consistent":
        from .consistent import consistent_parameters

        weights_full = np.tile(1.0 / sigma, len(fit_idx))
        pi = consistent_parameters(regressor, w_full * weights_full[:, None],
                                   y * weights_full, nominal_pi)
        estimate = k @ pi
        notes.append("physically consistent: every body's pseudo-inertia positive "
                     "semidefinite, armature and friction levels >= 0 (an SDP; the "
                     "standard deviations are the least-squares fit's)")
    else:
        # A full physical vector with these base parameters: the nominal one, moved the
        # least.
        pi = nominal_pi + np.linalg.pinv(k) @ (estimate - k @ nominal_pi)
    friction, offset = _friction_of(regressor, pi, nominal_friction)

    def predict(rows: np.ndarray) -> np.ndarray:
        return (base.columns(rows) @ estimate).reshape(-1, 3)

    w_hold = stacked(hold_idx) if len(hold_idx) else np.zeros((0, len(regressor.names)))
    return IdentificationResult(
        base=base, estimate=estimate, std=stds, covariance=covariance, nominal=nominal_b,
        significance=floor,
        kept_nominal=tuple(kept),
        parameters=pi, names=regressor.names, friction=friction, offset=offset,
        t_fit=t[fit_idx], tau_fit=tau[fit_idx], tau_model_fit=predict(w_full),
        t_holdout=t[hold_idx], tau_holdout=tau[hold_idx],
        tau_model_holdout=predict(w_hold) if len(hold_idx) else np.zeros((0, 3)),
        condition_number=float(np.linalg.cond(w / np.linalg.norm(w, axis=0))),
        sigma=sigma, notes=notes)


def _percent(x: float) -> str:
    return "not determined" if not np.isfinite(x) else f"{x:.0%}"


def _effort_limit(model, joint: str) -> float:
    tree = model.model
    jid = tree.getJointId(joint)
    return float(tree.effortLimit[tree.joints[jid].idx_v])


def _friction_of(regressor: ClosedChainRegressor, pi: np.ndarray,
                 nominal: FrictionParameters) -> tuple[FrictionParameters, np.ndarray]:
    """The friction law and offsets of a full parameter vector."""
    values = dict(zip(regressor.names, pi, strict=True))
    s = regressor.shape
    g1 = [values.get(f"stribeck.{i + 1}", 0.0) if s.stribeck(i) else nominal.gamma1[i]
          for i in range(3)]
    def level(name: str) -> float:  # at a bound of zero a fit may land a few ulp below
        x = float(values[name])
        return 0.0 if -ROUND_OFF_LEVEL < x < 0.0 else x

    levels = {"gamma4": tuple(level(f"coulomb.{i + 1}") for i in range(3)),
              "gamma6": tuple(level(f"viscous.{i + 1}") for i in range(3))}
    for name, what in (("gamma4", "Coulomb"), ("gamma6", "viscous")):
        negative = [i for i, x in enumerate(levels[name]) if x < 0]
        if negative:
            j = negative[0]
            raise IdentificationError(
                f"the fit gives joint {j + 1} a negative {what} level "
                f"({levels[name][j]:.4g}): friction that drives the joint; check the "
                "torques' sign and units, or fit with --bounded")
    friction = FrictionParameters(gamma1=tuple(g1), gamma2=s.gamma2, gamma3=s.gamma3,
                                  gamma4=levels["gamma4"], gamma5=s.gamma5,
                                  gamma6=levels["gamma6"])
    offset = np.array([values.get(f"offset.{i + 1}", 0.0) for i in range(3)])
    return friction, offset
