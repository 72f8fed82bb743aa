"""What ``delta-pin identify --parameters payload,friction`` writes (read-only over the fit).

``identified.toml`` is a robot table a study or ``validate --model`` reads: the known
robot's parameters with ``payload_mass`` stated, and the identified friction.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..reports.document import write_markdown_and_html
from ..robot.parameters import DeltaParameters
from .outputs import convention_lines, friction_lines, residual_figure
from .payload import CutoffPoint, PayloadFit


def identified_toml(fit: PayloadFit, model, command: str) -> str:
    """The robot table: the model's parameters with the payload, and the friction."""
    head = [f"# Identified by `{command}`: the payload and the friction of a known robot,",
            "# every other parameter kept at the robot's own values.", "[robot]"]
    head += convention_lines(model.joint_convention)  # the robot's own, kept
    params: DeltaParameters | None = model.parameters
    if params is not None:
        own = dataclasses.asdict(params)
        default = dataclasses.asdict(DeltaParameters())
        lines = [f"{k} = {float(v)!r}" for k, v in own.items()
                 if k != "payload_mass" and v is not None and v != default.get(k)]
        payload = params.payload_mass + fit.payload_mass
        body = ["", "[robot.parameters]", *lines, f"payload_mass = {payload!r}"]
    else:  # a URDF robot: no parameter table to put the payload in
        body = [f'urdf = "{model.source}"',
                f"# payload_mass = {fit.payload_mass!r} kg on the platform (a URDF robot "
                "takes no [robot.parameters]: add it to the URDF's platform link)"]
    friction = ["", *friction_lines(fit.friction)]
    return "\n".join(head + body + friction) + "\n"


def payload_summary(fit: PayloadFit, sweep: list[CutoffPoint]) -> dict:
    """The fit's figures (``summary.json``)."""
    unknowns = []
    for i, name in enumerate(fit.names):
        lo, hi = fit.interval(name)
        unknowns.append({"name": name, "estimate": float(fit.estimate[i]),
                         "std": float(fit.std[i]), "std_white_residual": float(fit.std_iid[i]),
                         "interval_95": [lo, hi]})
    plan = fit.plan
    return {
        "parameters": "payload,friction",
        "payload_mass_kg": fit.payload_mass,
        "platform_mass_kg": fit.platform_mass,
        "platform_with_payload_kg": fit.platform_mass + fit.payload_mass,
        "unknowns": unknowns,
        "friction": fit.friction.as_dict(),
        "nominal_friction": fit.nominal_friction.as_dict(),
        "offset_n_m": fit.offset.tolist(),
        "filter": {"motion_bandwidth_hz": plan.motion_hz, "cutoff_hz": plan.cutoff_hz,
                   "angle_cutoff_hz": plan.angle_cutoff_hz,
                   "rate_cutoff_hz": plan.rate_cutoff_hz,
                   "encoder_noise_rad2": plan.noise_variance, "order": plan.order,
                   "decimation": plan.decimation, "edge_samples": plan.edge,
                   "zero_order_hold": plan.zero_order_hold},
        "covariance_lags": fit.lags,
        "residual_sigma_n_m": fit.sigma.tolist(),
        "torque_rms_error_fit_n_m": fit.rms("fit").tolist(),
        "torque_rms_error_holdout_n_m": fit.rms("holdout").tolist(),
        "cutoff_sensitivity": [dataclasses.asdict(p) for p in sweep],
        "notes": list(fit.notes),
    }


def write_payload_identification(fit: PayloadFit, model, out: str | Path, command: str,
                                 sweep: list[CutoffPoint]) -> list[Path]:
    """identified.toml, summary.json, residuals.png and report.md/html in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    toml = out / "identified.toml"
    toml.write_text(identified_toml(fit, model, command))
    data = payload_summary(fit, sweep)
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(data, indent=2) + "\n")
    figure = residual_figure(fit, out / "residuals.png")
    rows = [[u["name"], f"{u['estimate']:.6g}", f"{u['std']:.3g}",
             f"{u['std_white_residual']:.3g}",
             f"[{u['interval_95'][0]:.6g}, {u['interval_95'][1]:.6g}]"]
            for u in data["unknowns"]]
    sweep_rows = [[f"{p.cutoff_hz:.3g}", f"{p.payload_mass:.6g}", f"{p.payload_std:.3g}",
                   ", ".join(f"{x:.4g}" for x in p.coulomb),
                   ", ".join(f"{x:.4g}" for x in p.viscous)] for p in sweep]
    hold = ", ".join(f"{x:.3g}" for x in data["torque_rms_error_holdout_n_m"])
    lo, hi = fit.interval("payload_mass")
    blocks = [
        ("h1", "The payload and friction of a known robot"),
        ("p", f"Written by `{command}`. Payload on the platform {fit.payload_mass:.5g} kg "
              f"(95% interval {lo:.5g} to {hi:.5g} kg); the platform with it "
              f"{fit.platform_mass + fit.payload_mass:.5g} kg. Held-out torque RMS error "
              f"[{hold}] N·m."),
        ("ul", data["notes"]),
        ("h2", "The unknowns"),
        ("p", "Standard deviations from the autocorrelation-consistent covariance; the "
              "column beside it is what the textbook covariance (white residual) would "
              "claim. Units: kg, N·m (Coulomb, offset), N·m·s/rad (viscous)."),
        ("table", ["unknown", "estimate", "std", "std if white", "95% interval"], rows),
        ("img", figure.name, "Joint torques: log against the identified model"),
        ("h2", "Sensitivity to the filter's cut-off"),
        ("p", "The same log refitted with the parallel filter's cut-off moved (the angles' "
              "filter moving with it). A result that moves more than its interval across "
              "this sweep depends on the filter, not on the log."),
        ("table", ["cut-off [Hz]", "payload [kg]", "std [kg]", "Coulomb [N·m]",
                   "viscous [N·m·s/rad]"], sweep_rows),
    ]
    paths = write_markdown_and_html(blocks, out, title="delta-pin identification")
    return [toml, summary_path, figure, *paths]


def payload_lines(fit: PayloadFit) -> list[str]:
    """The terminal's summary: payload and friction with their intervals."""
    lo, hi = fit.interval("payload_mass")
    lines = [f"payload {fit.payload_mass:.5g} kg (95% interval {lo:.5g} to {hi:.5g}; "
             f"platform with it {fit.platform_mass + fit.payload_mass:.5g} kg)"]
    for kind, unit in (("coulomb", "N m"), ("viscous", "N m s/rad")):
        parts = []
        for j in range(3):
            name = f"{kind}.{j + 1}"
            a, b = fit.interval(name)
            parts.append(f"{fit.value(name):.4g} [{a:.4g}, {b:.4g}]")
        lines.append(f"{kind}: " + "; ".join(parts) + f" {unit}")
    hold = ", ".join(f"{x:.3g}" for x in np.atleast_1d(fit.rms("holdout")))
    lines.append(f"held-out torque RMS error [{hold}] N m")
    return lines
