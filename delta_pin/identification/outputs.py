"""What an identification writes.

The identified robot (URDF, friction, a ``[robot]`` table), the base parameters with their
deviations, residual plots and a report.

The identified URDF is the nominal one with every link's inertial and every motor's rotor
inertia replaced by a full physical parameter vector that has exactly the identified base
parameters (the nominal vector moved the least: a minimum-norm change). Any such vector
gives the same torques, so the file is the identified model, whatever the unidentifiable
directions hold.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..exceptions import IdentificationError
from ..reports.document import write_markdown_and_html
from ..reports.figure import save, subplots
from ..robot.convention import IDENTITY, JointConvention
from .fit import IdentificationResult
from .regressor import INERTIAL_NAMES

#: Masses and first moments below this are written as zero (round-off of the fit).
ZERO_MASS = 1e-12


def _inertial_xml(values: dict[str, float], indent: str) -> str:
    m = values["m"]
    mc = np.array([values["mx"], values["my"], values["mz"]])
    i_origin = np.array([[values["Ixx"], values["Ixy"], values["Ixz"]],
                         [values["Ixy"], values["Iyy"], values["Iyz"]],
                         [values["Ixz"], values["Iyz"], values["Izz"]]])
    c = mc / m if abs(m) > ZERO_MASS else np.zeros(3)
    m = m if abs(m) > ZERO_MASS else 0.0
    # Parallel-axis theorem: I_origin = I_com + m (|c|^2 1 - c c^T).
    i_com = i_origin - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    f = "{:.17g}".format
    return (f"{indent}<inertial>\n"
            f"{indent}  <origin xyz=\"{f(c[0])} {f(c[1])} {f(c[2])}\" rpy=\"0 0 0\"/>\n"
            f"{indent}  <mass value=\"{f(m)}\"/>\n"
            f"{indent}  <inertia ixx=\"{f(i_com[0, 0])}\" ixy=\"{f(i_com[0, 1])}\" "
            f"ixz=\"{f(i_com[0, 2])}\" iyy=\"{f(i_com[1, 1])}\" iyz=\"{f(i_com[1, 2])}\" "
            f"izz=\"{f(i_com[2, 2])}\"/>\n"
            f"{indent}</inertial>")


def identified_urdf(text: str, result: IdentificationResult, bodies: tuple[str, ...],
                    actuated: tuple[str, ...]) -> str:
    """``text`` with the identified inertials and rotor inertias."""
    values = dict(zip(result.names, result.parameters, strict=True))
    for body in bodies:
        params = {p: values[f"{body}.{p}"] for p in INERTIAL_NAMES}
        if params["m"] < -ZERO_MASS:
            raise IdentificationError(
                f"the identified parameters give link {body!r} a negative mass "
                f"({params['m']:.3g} kg): no URDF holds it; fit with --method consistent "
                "(every body physically consistent), or, for a robot whose masses are "
                "known, its payload and friction alone (--parameters payload,friction)")
        if abs(params["m"]) <= ZERO_MASS:
            if any(abs(v) > ZERO_MASS for v in params.values()):
                raise IdentificationError(f"the identified parameters give link {body!r} "
                                          "inertia without mass; fit with --bounded, or "
                                          "its payload and friction alone (--parameters "
                                          "payload,friction)")
            continue  # a massless link stays massless
        empty = re.search(rf'( *)<link name="{re.escape(body)}"\s*/>', text)
        if empty is not None:  # a massless link: it gets an inertial if the fit gives one
            indent = empty.group(1)
            text = (text[:empty.start()] + f'{indent}<link name="{body}">\n'
                    + _inertial_xml(params, indent + "  ") + f"\n{indent}</link>"
                    + text[empty.end():])
            continue
        link = re.search(rf'<link name="{re.escape(body)}"\s*>(.*?)</link>', text, re.S)
        if link is None:
            raise ValueError(f"link {body!r} not found in the URDF")
        inner = link.group(1)
        block = re.search(r"( *)<inertial>.*?</inertial>", inner, re.S)
        if block is not None:
            new_inner = (inner[:block.start()] + _inertial_xml(params, block.group(1))
                         + inner[block.end():])
        else:
            new_inner = "\n" + _inertial_xml(params, "    ") + inner
        text = text[:link.start(1)] + new_inner + text[link.end(1):]
    for joint in actuated:
        armature = values[f"armature.{joint}"]
        trans = re.search(rf'<transmission[^>]*>(?:(?!</transmission>).)*?<joint name="'
                          rf'{re.escape(joint)}".*?</transmission>', text, re.S)
        if trans is None:
            raise ValueError(f"no transmission for joint {joint!r}")
        block = trans.group(0)
        ratio = re.search(r'<drake:gear_ratio value="([^"]+)"', block)
        gear = float(ratio.group(1)) if ratio else 1.0
        new = re.sub(r'<drake:rotor_inertia value="[^"]+"',
                     f'<drake:rotor_inertia value="{armature / gear**2:.17g}"', block)
        text = text[:trans.start()] + new + text[trans.end():]
    return text


def toml_vector(values) -> str:
    """A TOML array of floats, each to round-trip precision."""
    return "[" + ", ".join(f"{float(x):.17g}" for x in values) + "]"


#: The friction law's coefficients, as a robot table lists them.
FRICTION_KEYS = ("gamma1", "gamma2", "gamma3", "gamma4", "gamma5", "gamma6")


def convention_lines(convention: JointConvention) -> list[str]:
    """A robot table's joint convention (none for the model's own)."""
    if convention.is_identity:
        return []
    return [f"joint_sign = {toml_vector(convention.sign)}",
            f"joint_offset = {toml_vector(convention.offset)}"]


def friction_lines(friction) -> list[str]:
    """A robot table's ``[robot.friction]``."""
    return ["[robot.friction]",
            *(f"{k} = {toml_vector(getattr(friction, k))}" for k in FRICTION_KEYS)]


def _robot_toml(urdf_name: str, result: IdentificationResult, command: str,
                convention: JointConvention = IDENTITY) -> str:
    lines = [f"# Identified by `{command}`.",
             "# A study takes this [robot] table (copy it into the study file, with the URDF's",
             "# path relative to it); `delta-pin validate --model robot.toml` reads it as is.",
             "[robot]", f'urdf = "{urdf_name}"', *convention_lines(convention), "",
             *friction_lines(result.friction)]
    return "\n".join(lines) + "\n"


def draw_residuals(result):
    """The log's torques with the model's drawn over them, and the residual beside them.

    Any fit with ``t_fit``, ``tau_fit``, ``tau_model_fit``, their holdout twins and
    ``rms`` (the base-parameter fit and the known-robot one). The log is drawn wide and
    light beneath, the model thin and dark over it, so both stay visible where they agree;
    the residual panel shows what the overlay cannot.
    """
    fig, axes = subplots(3, 2, figsize=(12, 8), sharex=True,
                         gridspec_kw={"width_ratios": (1.6, 1)})
    parts = [("fit", result.t_fit, result.tau_fit, result.tau_model_fit, "C0", "C1")]
    if len(result.t_holdout):
        parts.append(("held out", result.t_holdout, result.tau_holdout,
                      result.tau_model_holdout, "C2", "C3"))
    for j in range(3):
        ax, err = axes[j, 0], axes[j, 1]
        for name, t, log, model, c_log, c_model in parts:
            ax.plot(t, log[:, j], lw=2.2, alpha=0.45, color=c_log, label=f"log, {name}")
            ax.plot(t, model[:, j], lw=0.7, color=c_model, label=f"model, {name}")
            err.plot(t, log[:, j] - model[:, j], lw=0.6, color=c_log,
                     label=f"log − model, {name}")
        ax.set_ylabel(f"τ{j + 1} [N·m]")
        err.set_ylabel(f"τ{j + 1} residual [N·m]")
        for a in (ax, err):
            a.grid(alpha=0.3)
    axes[0, 0].legend(ncol=2, fontsize=7, loc="upper right")
    axes[0, 1].legend(fontsize=7, loc="upper right")
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    rms = ", ".join(f"{x:.3g}" for x in result.rms("holdout"))
    fig.suptitle(f"Joint torques: the log (filtered) against the identified model "
                 f"(held-out RMS [{rms}] N·m)", fontsize=10)
    return fig


def residual_figure(result, path: Path) -> Path:
    """:func:`draw_residuals` written as ``path`` (PNG) and beside it as PDF."""
    path = Path(path)
    return save(draw_residuals(result), path.parent, path.stem, ("png", "pdf"))[0]


def summary(result: IdentificationResult) -> dict:
    """The identification's figures (``summary.json``)."""
    base = result.base
    return {
        "base_parameters": [
            {"name": base.label(b), "grouping": base.grouping(b),
             "nominal": float(result.nominal[b]), "estimate": float(result.estimate[b]),
             "std": float(result.std[b]), "relative_std": float(result.relative_std[b]),
             "status": "kept nominal" if b in result.kept_nominal else "identified"}
            for b in range(base.rank)],
        "unidentifiable": base.unidentifiable_names(),
        "friction": result.friction.as_dict(),
        "offset_n_m": result.offset.tolist(),
        "condition_number": result.condition_number,
        "residual_sigma_n_m": result.sigma.tolist(),
        "torque_rms_error_fit_n_m": result.rms("fit").tolist(),
        "torque_rms_error_holdout_n_m": result.rms("holdout").tolist(),
        "samples_fit": len(result.t_fit),
        "samples_holdout": len(result.t_holdout),
        "notes": list(result.notes),
    }


def write_identification(result: IdentificationResult, model, out: str | Path,
                         command: str = "delta-pin identify") -> list[Path]:
    """Write an identification's files into ``out``.

    identified.urdf, friction.json, robot.toml, base_parameters.csv, summary.json,
    residuals.png and report.md/html.
    """
    import dataclasses

    from .consistent import consistency_violations, consistent_realisation
    from .regressor import ClosedChainRegressor

    regressor = ClosedChainRegressor(model)
    bad = consistency_violations(regressor, result.parameters)
    if bad:  # the same base parameters, realised by bodies that can exist, if any can
        # Kept nominal: its significant size; otherwise its deviation, floored where the
        # torques cannot tell (1e-6 of the significant size: 1e-8 of the torques' RMS).
        std = np.maximum(np.where(result.std > 0, result.std, result.significance),
                         1e-6 * result.significance)
        found = consistent_realisation(regressor, result.base.matrix, result.estimate, std,
                                       result.parameters)
        if found is not None and not consistency_violations(regressor, found[0]):
            result = dataclasses.replace(result, parameters=found[0], notes=[
                *result.notes, "identified.urdf: a physically consistent realisation of the "
                f"identified base parameters (each within {found[1]:.2g} standard deviations "
                "of its estimate); the full parameters nearest the nominal were not"])
            bad = []
    if bad:  # before any file: an identified URDF only when every body can exist
        body, lowest = bad[0]
        raise IdentificationError(
            f"the identified parameters give {len(bad)} links a mass distribution no body "
            f"has (link {body!r}: its pseudo-inertia's lowest eigenvalue {lowest:.3g}); "
            "fit with --method consistent (every body physically consistent), or, for a "
            "robot whose masses are known, its payload and friction alone (--parameters "
            "payload,friction)")
    text = identified_urdf(model.urdf_text, result, regressor.bodies, model.actuated_names)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    urdf = out / "identified.urdf"
    urdf.write_text(text)
    friction = out / "friction.json"
    friction.write_text(json.dumps(result.friction.as_dict(), indent=2) + "\n")
    robot = out / "robot.toml"
    robot.write_text(_robot_toml(urdf.name, result, command, model.joint_convention))
    data = summary(result)
    alone = [b for b in range(result.base.rank)
             if np.count_nonzero(result.base.matrix[b]) == 1
             and result.base.names[np.flatnonzero(result.base.matrix[b])[0]] == "platform.m"]
    if not alone and "platform.m" in result.names:
        data["notes"].append(
            "the platform's mass is no base parameter of its own (it appears only grouped "
            "with the rods' inertias): identified.urdf's platform mass is one of many that "
            "give the same torques, not the platform's; for the payload fit it alone "
            "(--parameters payload,friction)")
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(data, indent=2) + "\n")
    table = out / "base_parameters.csv"
    lines = ["name,grouping,nominal,estimate,std,relative_std,status"]
    lines += [f"{p['name']},\"{p['grouping']}\",{p['nominal']!r},{p['estimate']!r},"
              f"{p['std']!r},{p['relative_std']!r},{p['status']}"
              for p in data["base_parameters"]]
    table.write_text("\n".join(lines) + "\n")
    figure = residual_figure(result, out / "residuals.png")
    rows = [[p["name"], f"`{p['grouping']}`", f"{p['nominal']:.6g}", f"{p['estimate']:.6g}",
             f"{p['std']:.3g}", f"{100 * p['relative_std']:.2g}%", p["status"]]
            for p in data["base_parameters"]]
    hold = ", ".join(f"{x:.3g}" for x in data["torque_rms_error_holdout_n_m"])
    fit = ", ".join(f"{x:.3g}" for x in data["torque_rms_error_fit_n_m"])
    f = result.friction
    blocks = [
        ("h1", "Identification of the Delta's inertial and friction parameters"),
        ("p", f"Written by `{command}`: {data['samples_fit']} samples fitted, "
              f"{data['samples_holdout']} held out. Condition number of the scaled base "
              f"regressor: {result.condition_number:.4g}."),
        ("ul", data["notes"]),
        ("h2", "Cross-validation"),
        ("p", f"Torque RMS error per joint on the fitted part [{fit}] N·m (the noise floor "
              f"the model reaches), on the held-out part [{hold}] N·m."),
        ("img", figure.name, "Joint torques: log against the identified model"),
        ("h2", "Friction"),
        ("p", f"Coulomb γ4 = {', '.join(f'{x:.4g}' for x in f.gamma4)} N·m (shape γ5 = "
              f"{', '.join(f'{x:g}' for x in f.gamma5)} s/rad fixed); viscous γ6 = "
              f"{', '.join(f'{x:.4g}' for x in f.gamma6)} N·m·s/rad; offsets "
              f"{', '.join(f'{x:.3g}' for x in result.offset)} N·m."),
        ("h2", "Base parameters"),
        ("p", "Each is one physical parameter plus the ones it is grouped with (Gautier's "
              "base parameters, found by QR with column pivoting). Relative deviation: "
              "the standard deviation over the larger of the estimate and the parameter's "
              "significant size."),
        ("table", ["base parameter", "grouping", "nominal", "identified", "std", "rel. std",
                   "status"], rows),
        ("h2", "Unidentifiable"),
        ("p", "No torque depends on these (never fitted): "
              + (", ".join(f"`{n}`" for n in data["unidentifiable"]) or "none") + "."),
    ]
    paths = write_markdown_and_html(blocks, out, title="delta-pin identification")
    return [urdf, friction, robot, summary_path, table, figure, *paths]
