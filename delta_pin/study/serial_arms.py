"""The virtual sensor on serial arms, with the true zeta from Pinocchio's dynamics.

PD, the virtual sensor and computed torque run on arms shipped by example-robot-data.
The virtual sensor only needs I, so nothing in it is specific to the Delta. Each arm is
its own plant (ABA plus friction); I is the diagonal of M at the home pose (what a user
would read off the link and rotor inertias); the PD gains place every joint's nominal
poles I s^2 + kd s + kp at the same natural frequency and damping.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..analysis.metrics import compute_metrics
from ..controllers import ComputedTorqueController, PDController, PDGains, VirtualSensorController
from ..exceptions import SimulationError
from ..observers import ObserverGains
from ..reports.figure import subplots
from ..robot.parameters import FrictionParameters
from ..robot.serial import SerialModel
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import joint_sinusoid

COLOURS = {"pd_only": "tab:blue", "virtual_sensor": "tab:orange",
           "virtual_sensor_standard": "tab:green", "computed_torque_exact": "tab:red"}


@dataclass(frozen=True)
class SerialStudySettings:
    """The serial-arm scenario.

    Attributes:
        arms: example-robot-data arms (see ``delta_pin.robot.serial.EXAMPLE_ARMS``).
        duration: [s]. amplitude: joint sinusoid amplitude [rad]. period: [s].
        natural_frequency: of the PD's nominal poles [rad/s]. damping: their ratio [-].
        noise_variance: on each measured angle [rad^2] (encoder-like by default; the
            paper's 1e-3 would put hundreds of N m of noise through these gains).
        coulomb, coulomb_rate, viscous: friction on every joint [N m, s/rad, N m s/rad].
        seed: noise seed.

    """

    arms: tuple[str, ...] = ("ur5", "panda")
    duration: float = 5.0
    amplitude: float = 0.3
    period: float = 2.0
    natural_frequency: float = 30.0
    damping: float = 1.0
    noise_variance: float = 1e-8
    coulomb: float = 0.5
    coulomb_rate: float = 50.0
    viscous: float = 0.5
    seed: int = 0


def run_serial_study(settings: SerialStudySettings | None = None, progress: bool = False
                     ) -> dict[str, dict[str, dict]]:
    """Arm -> controller -> {"result", "metrics", "error"}; a failed run keeps its partial."""
    settings = settings or SerialStudySettings()
    out: dict[str, dict[str, dict]] = {}
    for arm_name in settings.arms:
        arm = SerialModel.example(arm_name)
        n = arm.n_joints
        friction = FrictionParameters.uniform(n, settings.coulomb, settings.coulomb_rate,
                                              settings.viscous)
        sim = SimulationSettings(duration=settings.duration, seed=settings.seed,
                                 noise_variance=settings.noise_variance,
                                 max_joint_angle=2 * math.pi)  # a runaway guard, not limits
        home = np.zeros(n)
        ref = joint_sinusoid(sim.times(), home, settings.amplitude, settings.period,
                             arm.end_effector_position)
        pd = PDGains.for_poles(arm.known_inertia, settings.natural_frequency, settings.damping)
        controllers = {
            "pd_only": PDController(pd),
            "virtual_sensor": VirtualSensorController(arm.known_inertia, pd),
            "virtual_sensor_standard": VirtualSensorController(
                arm.known_inertia, pd, ObserverGains(z2_form="standard")),
            "computed_torque_exact": ComputedTorqueController(arm, friction, pd),
        }
        out[arm_name] = {}
        for name, controller in controllers.items():
            try:
                result = simulate(arm, controller, ref, sim, friction, progress=progress,
                                  label=f"{arm_name}/{name}")
                error = None
            except SimulationError as exc:
                result, error = exc.partial, str(exc)
            metrics = compute_metrics(result) if result is not None and result.n > 1 else None
            out[arm_name][name] = {"result": result, "metrics": metrics, "error": error}
    return out


def write_serial_report(study: dict[str, dict[str, dict]], settings: SerialStudySettings,
                        out: str | Path) -> list[Path]:
    """``report.md``, ``metrics.json`` and one figure per arm into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    lines = ["# The virtual sensor on serial arms", "",
             "Written by `python studies/serial_arm.py`. Plants: the arms' URDFs from "
             "example-robot-data through Pinocchio (ABA), with Coulomb "
             f"{settings.coulomb} N·m (rate {settings.coulomb_rate} s/rad) and viscous "
             f"{settings.viscous} N·m·s/rad friction on every joint; I = diag M(home); PD "
             f"poles at {settings.natural_frequency} rad/s, damping {settings.damping}; "
             f"joint sinusoids of {settings.amplitude} rad, period {settings.period} s; "
             f"noise variance {settings.noise_variance:g} rad²; observer λ1 = 50, "
             "λ2 = 5000 (the paper's), x̂1(0) = 0.5 rad.", "",
             "| arm | controller | joint error RMS, last second, worst joint [rad] | "
             "end-effector error RMS [mm] | ζ̂ error RMS after convergence, worst [N·m] | "
             "sup |ζ/I| [rad/s²] | stopped |", "|---|---|---|---|---|---|---|"]
    table = {}
    for arm, runs in study.items():
        fig, axes = subplots(2, 1, figsize=(9, 6.5), sharex=True)
        for name, rec in runs.items():
            met, r = rec["metrics"], rec["result"]
            table.setdefault(arm, {})[name] = {
                "metrics": None if met is None else met.to_dict(), "error": rec["error"]}
            if met is None:
                lines.append(f"| {arm} | {name} | - | - | - | - | {rec['error']} |")
                continue
            zeta = "-" if met.zeta_error_rms is None else f"{max(met.zeta_error_rms):.3g}"
            stopped = (rec["error"] or "").replace("\n", " ")
            lines.append(f"| {arm} | {name} | {max(met.joint_error_rms_last_second):.3g} | "
                         f"{met.ee_error_rms_mm:.2f} | {zeta} | {met.rho_measured:.3g} | "
                         f"{stopped} |")
            colour = COLOURS.get(name)
            err = np.max(np.abs(r.theta - r.theta_ref), axis=1)
            axes[0].semilogy(r.t, np.maximum(err, 1e-9), lw=0.8, label=name, color=colour)
            if r.has_estimate:
                axes[1].semilogy(r.t, np.maximum(np.max(np.abs(r.zeta_hat - r.zeta), axis=1),
                                                 1e-9), lw=0.6, label=name, color=colour)
        axes[0].set_ylabel("worst joint error |θ − θd| [rad]")
        axes[1].set_ylabel("worst |ζ̂ − ζ| [N·m]")
        axes[1].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=8)
        fig.suptitle(f"{arm}: PD, virtual sensor and computed torque on the exact arm")
        fig.tight_layout()
        path = out / f"{arm}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    lines.append("")
    lines += [f"![{arm}]({arm}.png)\n" for arm in study]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    metrics = out / "metrics.json"
    metrics.write_text(json.dumps({"settings": asdict(settings), "runs": table}, indent=2) + "\n")
    return paths + [report, metrics]
