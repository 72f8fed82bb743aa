"""The ground-truth zeta validator: how far someone's zeta_hat is from the true zeta.

Given a joint log and a model, the true lumped disturbance is Eq. (4) with its errata fixed
(docs/reading-the-paper.md): zeta = -(M~ theta_ddot + C theta_dot + G + tau_F), M~ = M - I. The
log's consistency with the model is the inverse-dynamics residual
tau - (M theta_ddot + C theta_dot + G + tau_F), round-off for a log of the model itself.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..console import Progress
from ..exceptions import ParameterError
from ..io.logs import TIME_UNITS, JointLog, read_log, write_log
from ..kernel.reduced_terms import served_dynamics
from ..observers.gain_conditions import assess_gains
from ..robot.convention import IDENTITY, log_in_model_convention
from ..robot.parameters import FrictionParameters
from .differentiation import SavitzkyGolay


@dataclass(frozen=True)
class ValidationSettings:
    """What the validator assumes.

    Attributes:
        after: zeta_hat error statistics start at this time [s] (the observer's transient).
        rho_assumed: the bound of Eq. (8) the observer was designed for [rad/s^2].
        lambda1, lambda2: the observer gains whose conditions are checked.
        differentiator: used for rates and accelerations missing from the log.
        time_unit: the unit of the log's ``t`` column (a key of ``TIME_UNITS``), or None
            for seconds with a plausibility check on the spacing.

    """

    after: float = 0.5
    rho_assumed: float = 100.0
    lambda1: float = 50.0
    lambda2: float = 5000.0
    differentiator: SavitzkyGolay = field(default_factory=SavitzkyGolay)
    time_unit: str | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.after) and self.after >= 0):
            raise ParameterError("after", self.after, "a time >= 0 [s]")
        for name in ("rho_assumed", "lambda1", "lambda2"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a positive number")
        if self.time_unit is not None and self.time_unit not in TIME_UNITS:
            raise ParameterError("time_unit", self.time_unit, f"one of {sorted(TIME_UNITS)}")


@dataclass
class ValidationResult:
    """Per-sample true zeta, residual and the summary (``summary.json``)."""

    t: np.ndarray
    zeta: np.ndarray
    zeta_hat: np.ndarray | None
    residual: np.ndarray
    summary: dict


def _n_joints(model: object) -> int:
    return len(model.known_inertia)  # type: ignore[attr-defined]


def validate(log: JointLog | str | Path, model: object,
             friction: FrictionParameters | None = None,
             settings: ValidationSettings | None = None, progress: bool = False
             ) -> ValidationResult:
    """True zeta along ``log`` from ``model`` (a DeltaModel or SerialModel) and ``friction``.

    A Delta's dynamics come from the compiled kernel where it builds (equal to Pinocchio's
    to 1e-12; ``summary["dynamics"]`` says which served them); ``progress`` shows a bar.

    Args:
        log: a :class:`JointLog`, the path of a CSV/NPZ log, or of a ROS 2 bag (read with
            :func:`delta_pin.io.bags.read_bag`'s defaults: ``/joint_states``, the model's
            joint names; call it yourself for other topics or resampling).
        model: anything with ``dynamics(theta, theta_dot) -> (M, c, g)`` and
            ``known_inertia``.
        friction: the joints' friction; None for none.
        settings: convergence time, assumed rho, observer gains, differentiator.
        progress: show a progress bar (or lines, in a log) over the samples.

    """
    settings = settings or ValidationSettings()
    n = _n_joints(model)
    if not isinstance(log, JointLog):
        from ..io.bags import is_bag, read_bag

        log = (read_bag(log, n, default_names=tuple(getattr(model, "actuated_names", ())))
               if is_bag(log) else read_log(log, n, settings.time_unit))
    if log.n_joints != n:
        raise ParameterError("log", log.source, f"{n} joints as the model has; it has "
                                                f"{log.n_joints}")
    log = log_in_model_convention(log, getattr(model, "joint_convention", IDENTITY))
    friction = FrictionParameters.none(n) if friction is None else friction
    if friction.n_joints != n:
        raise ParameterError("friction", friction.n_joints,
                             f"{n} values per coefficient, one per joint of the model")
    dt = log.dt
    sg = settings.differentiator
    derivatives = {}
    theta_dot = log.theta_dot
    if theta_dot is None:
        theta_dot = sg.derivative(log.theta, dt, 1)
        derivatives["theta_dot"] = "estimated"
    else:
        derivatives["theta_dot"] = "from the log"
    theta_ddot = log.theta_ddot
    if theta_ddot is None:
        theta_ddot = (sg.derivative(log.theta_dot, dt, 1) if log.theta_dot is not None
                      else sg.derivative(log.theta, dt, 2))
        derivatives["theta_ddot"] = "estimated"
    else:
        derivatives["theta_ddot"] = "from the log"
    if "estimated" in derivatives.values():
        derivatives["differentiator"] = sg.describe(dt)

    inertia = model.known_inertia  # type: ignore[attr-defined]
    samples = len(log.t)
    zeta = np.empty((samples, n))
    residual = np.empty((samples, n))
    served = served_dynamics(model)  # a Delta's through the kernel: the same to 1e-12
    with Progress("validate", samples, progress, unit="sample") as bar:
        for k in range(samples):
            mass, coriolis, grav = served.dynamics(log.theta[k], theta_dot[k])  # type: ignore
            tau_f = friction.torque(theta_dot[k])
            # Eq. (4) with its sign fixed (docs/reading-the-paper.md, errata): M~ = M - I.
            zeta[k] = -((mass - inertia) @ theta_ddot[k] + coriolis + grav + tau_f)
            residual[k] = log.tau[k] - (mass @ theta_ddot[k] + coriolis + grav + tau_f)
            bar.advance()

    diag = np.diag(inertia)
    rho = float(np.max(np.abs(zeta) / diag))
    gains = assess_gains(settings.lambda1, settings.lambda2, rho)
    summary: dict = {
        "log": log.source,
        "dynamics": "compiled kernel" if served is not model else "the model's own",
        "log_notes": list(log.notes),
        "resampled": log.resampled,
        "samples": samples,
        "dt_s": dt,
        "n_joints": n,
        "model": getattr(model, "source", type(model).__name__),
        "known_inertia_kg_m2": diag.tolist(),
        "friction": friction.as_dict(),
        "derivatives": derivatives,
        "after_s": settings.after,
        "zeta_rms": np.sqrt(np.mean(zeta**2, axis=0)).tolist(),
        "inverse_dynamics_residual_rms": np.sqrt(np.mean(residual**2, axis=0)).tolist(),
        "inverse_dynamics_residual_max": np.max(np.abs(residual), axis=0).tolist(),
        "rho_measured": rho,
        "rho_assumed": settings.rho_assumed,
        "eq8_holds": rho < settings.rho_assumed,
        "lambda1": settings.lambda1,
        "lambda2": settings.lambda2,
        "condition_15_holds": next(g.holds for g in gains if g.condition == "paper_eq15"),
        "gain_conditions": {g.condition: {"source": g.source, "holds": g.holds,
                                          "rho_max": g.rho_max, "margin": g.margin}
                            for g in gains},
        "zeta_error_rms": None,
        "zeta_error_max": None,
    }
    if log.zeta_hat is not None:
        window = log.t >= log.t[0] + settings.after
        if not np.any(window):
            raise ParameterError("after", settings.after,
                                 f"a time shorter than the log ({log.t[-1] - log.t[0]:.6g} s)")
        err = log.zeta_hat[window] - zeta[window]
        summary["zeta_error_rms"] = np.sqrt(np.mean(err**2, axis=0)).tolist()
        summary["zeta_error_max"] = np.max(np.abs(err), axis=0).tolist()
    return ValidationResult(log.t, zeta, log.zeta_hat, residual, summary)


def write_validation(result: ValidationResult, out: str | Path) -> list[Path]:
    """Write ``summary.json``, ``zeta.csv``, ``zeta.png`` and ``zeta.pdf`` into ``out``."""
    from ..reports.validation_figure import plot_zeta

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "summary.json", out / "zeta.csv"]
    paths[0].write_text(json.dumps(result.summary, indent=2) + "\n")
    write_log(paths[1], result.t, zeta=result.zeta, zeta_hat=result.zeta_hat,
              residual=result.residual)
    return paths + plot_zeta(result, out / "zeta.png")


def measured_rho(log: JointLog | str | Path, model: object,
                 friction: FrictionParameters) -> float:
    """Sup |zeta / I| along ``log`` [rad/s^2]: the bound of Eq. (8) the log shows.

    rho needs no convergence window, so a log shorter than :func:`validate`'s default
    window is fine.
    """
    return validate(log, model, friction, ValidationSettings(after=0.0)).summary["rho_measured"]
