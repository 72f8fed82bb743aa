"""Metrics shared by every study, computed from a :class:`SimulationResult` only."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..simulation.result import SimulationResult

#: The observer has converged once |theta - x1_hat| stays below
#: max(CONVERGENCE_FLOOR_RAD, 3 noise standard deviations) on every joint, for at least the
#: last CONVERGED_FRACTION_OF_RUN of the run (a last-sample "convergence" does not count).
CONVERGENCE_FLOOR_RAD = 1e-3
CONVERGED_FRACTION_OF_RUN = 0.2


@dataclass(frozen=True)
class RunMetrics:
    """Tracking, effort and estimation figures of one run (per joint where a list).

    Attributes:
        joint_error_rms, joint_error_max: |theta - theta_d| over the run [rad].
        joint_error_rms_last_second, joint_error_max_last_second: over the last 1 s [rad].
        ee_error_rms_mm, ee_error_max_mm: platform position error [mm].
        ee_error_rms_last_second_mm: over the last 1 s [mm].
        torque_rms, torque_peak: [N m].
        chattering_index: mean |tau_k - tau_k-1| [N m].
        zeta_error_rms: RMS of zeta_hat - zeta after the observer converged [N m]; None
            without an estimate.
        zeta_error_rms_whole_run: the same over the whole run [N m]; None without one.
        observer_convergence_time: first time after which |theta - x1_hat| stays in the
            band [s]; None without an observer or when it does not settle for at least the
            last CONVERGED_FRACTION_OF_RUN of the run.
        rho_measured: sup |zeta / I| over the run, the rho of Eq. (8) [rad/s^2].
        closure_residual_max: largest closure residual before projection [m].
        duration: simulated time [s].

    """

    joint_error_rms: list[float]
    joint_error_max: list[float]
    joint_error_rms_last_second: list[float]
    joint_error_max_last_second: list[float]
    ee_error_rms_mm: float
    ee_error_max_mm: float
    ee_error_rms_last_second_mm: float
    torque_rms: list[float]
    torque_peak: list[float]
    chattering_index: list[float]
    zeta_error_rms: list[float] | None
    zeta_error_rms_whole_run: list[float] | None
    observer_convergence_time: float | None
    rho_measured: float
    closure_residual_max: float
    duration: float

    def to_dict(self) -> dict:
        """A JSON-ready dictionary."""
        return asdict(self)


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(x**2, axis=0))


def compute_metrics(result: SimulationResult, noise_std: float | None = None) -> RunMetrics:
    """All metrics of ``result``; ``noise_std`` [rad] widens the convergence band."""
    if noise_std is None:
        noise_std = float(np.sqrt(result.config.get("settings", {}).get("noise_variance", 0.0)))
    t = result.t
    if len(t) < 2:
        raise ValueError(f"a result with {len(t)} samples has no metrics; expected at least 2")
    last = t >= t[-1] - 1.0 + 1e-12
    err = result.theta - result.theta_ref
    ee = np.linalg.norm(result.platform - result.platform_ref, axis=1) * 1e3
    inertia = np.array(result.config.get("known_inertia_kg_m2", [1.0, 1.0, 1.0]))
    zeta_err = zeta_err_all = conv = None
    if result.has_estimate:
        band = max(CONVERGENCE_FLOOR_RAD, 3.0 * noise_std)
        outside = np.any(np.abs(result.theta - result.x1_hat) > band, axis=1)
        idx = np.flatnonzero(outside)
        start = 0 if len(idx) == 0 else idx[-1] + 1
        if start <= (1.0 - CONVERGED_FRACTION_OF_RUN) * len(t):
            conv = float(t[start])
            zeta_err = _rms(result.zeta_hat[start:] - result.zeta[start:]).tolist()
        zeta_err_all = _rms(result.zeta_hat - result.zeta).tolist()
    return RunMetrics(
        joint_error_rms=_rms(err).tolist(),
        joint_error_max=np.max(np.abs(err), axis=0).tolist(),
        joint_error_rms_last_second=_rms(err[last]).tolist(),
        joint_error_max_last_second=np.max(np.abs(err[last]), axis=0).tolist(),
        ee_error_rms_mm=float(np.sqrt(np.mean(ee**2))),
        ee_error_max_mm=float(np.max(ee)),
        ee_error_rms_last_second_mm=float(np.sqrt(np.mean(ee[last] ** 2))),
        torque_rms=_rms(result.tau).tolist(),
        torque_peak=np.max(np.abs(result.tau), axis=0).tolist(),
        chattering_index=np.mean(np.abs(np.diff(result.tau, axis=0)), axis=0).tolist(),
        zeta_error_rms=zeta_err,
        zeta_error_rms_whole_run=zeta_err_all,
        observer_convergence_time=conv,
        rho_measured=float(np.max(np.abs(result.zeta) / inertia)),
        closure_residual_max=float(np.nanmax(result.closure_residual)),
        duration=float(t[-1] - t[0] + (t[1] - t[0])),
    )
