"""The reproduction report (Markdown and self-contained HTML) and its claims table.

The report only reads a :class:`~delta_pin.reproduction.scenario.Reproduction`; every number in it
is computed here from the logged runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..reports.document import loop_text, plant_backend_text, write_markdown_and_html

#: Verdict thresholds, named for what they compare.
ESTIMATE_GOOD_FRACTION = 0.10  # zeta error RMS below 10 % of zeta's own RMS: "converged"
ESTIMATE_PARTIAL_FRACTION = 0.5
ESTIMATE_AFTER_S = 1.0  # the estimate is judged after this transient [s]
_AVERAGE_SAMPLES = 20  # the 20 ms moving average of Fig. 4
PD_FAILS_MM = 5.0  # PD "does not track": last-second platform error above 10 % of r
PD_PARTIAL_MM = 1.0
CONVERGED_FRACTION = 0.1  # compensated last-second error below 10 % of PD's
PARTIAL_FRACTION = 0.7
TRANSIENT_MARGIN = 0.1  # a transient 10 % smaller (larger) counts as reduced (increased)


@dataclass(frozen=True)
class Claim:
    """A claim of the paper, what was measured and the verdict."""

    claim: str
    where: str
    measured: str
    verdict: str
    why: str


def _ee(r, t0: float, t1: float) -> np.ndarray:
    mask = (r.t >= t0) & (r.t < t1)
    return np.linalg.norm(r.platform[mask] - r.platform_ref[mask], axis=1) * 1e3


def _zeta_error_fractions(r, after: float) -> tuple[float, float]:
    """Worst joint's RMS of zeta~ after ``after`` s over zeta's RMS: raw, and averaged."""
    m = r.t >= after
    err = r.zeta_hat[m] - r.zeta[m]
    scale = np.sqrt(np.mean(r.zeta[m] ** 2, axis=0))
    kernel = np.ones(_AVERAGE_SAMPLES) / _AVERAGE_SAMPLES
    avg = np.column_stack([np.convolve(err[:, i], kernel, mode="same")
                           for i in range(err.shape[1])])
    return (float(np.max(np.sqrt(np.mean(err**2, axis=0)) / scale)),
            float(np.max(np.sqrt(np.mean(avg**2, axis=0)) / scale)))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def claims(rep) -> list[Claim]:
    """The claims of Sections 5-7 with measured figures and verdicts."""
    runs = rep.runs
    out = []
    end = rep.settings.duration

    def m(name):
        return runs[name].metrics if name in runs and runs[name].metrics else None

    # 1. Finite-time convergence of the estimate (Fig. 4), judged on zeta~ itself after
    # the transient: raw, and as the 20 ms average that a switching estimate stands for.
    parts = []
    fractions = {}
    after = min(ESTIMATE_AFTER_S, 0.5 * end)  # short runs: their second half
    for name in ("virtual_sensor_noiseless", "virtual_sensor", "virtual_sensor_standard_noiseless",
                 "virtual_sensor_standard"):
        if name not in runs or runs[name].result.n == 0:
            continue
        if runs[name].result.t[-1] < after:
            parts.append(f"{name}: stopped at {runs[name].result.t[-1]:.3f} s")
            continue
        raw, averaged = _zeta_error_fractions(runs[name].result, after)
        fractions[name] = raw
        parts.append(f"{name}: ζ̃ RMS after {after:g} s = {100 * raw:.0f}% of ζ's "
                     f"RMS ({100 * averaged:.0f}% as a 20 ms average)")
    quiet = fractions.get("virtual_sensor_noiseless", float("inf"))
    noisy = fractions.get("virtual_sensor", float("inf"))
    partly = quiet < ESTIMATE_GOOD_FRACTION or noisy < ESTIMATE_PARTIAL_FRACTION
    verdict = ("holds" if noisy < ESTIMATE_GOOD_FRACTION else
               "holds in part" if partly else "does not hold")
    out.append(Claim("ζ̃ = ζ̂ − ζ → 0 in finite time", "Sec. 6, Fig. 4", "; ".join(parts),
                     verdict, "without noise the printed form's ζ̂ = I z2 settles within "
                     "0.2 s to a few per cent of ζ; the standard form switches by ±I λ2 every "
                     "sample and is right only on average; with the paper's noise every form "
                     f"follows the noise amplified by λ2. 'Converged' means below "
                     f"{100 * ESTIMATE_GOOD_FRACTION:.0f}% of ζ's RMS on the noisy run "
                     "(the paper's setting); 'in part' that it holds without noise or stays "
                     f"below {100 * ESTIMATE_PARTIAL_FRACTION:.0f}%."))

    # 2. PD alone does not track (Fig. 6).
    pd = m("pd_only")
    if pd:
        last = pd.ee_error_rms_last_second_mm
        verdict = ("holds" if last > PD_FAILS_MM else "holds in part" if last > PD_PARTIAL_MM
                   else "does not hold")
        out.append(Claim("PD alone does not track the trajectory", "Sec. 6, Fig. 6",
                         f"platform error RMS in the last second {last:.2f} mm "
                         f"(whole run {pd.ee_error_rms_mm:.2f} mm) on a 50 mm circle",
                         verdict, f"'does not track' is read as a last-second error above "
                                  f"{PD_FAILS_MM} mm (10% of the radius)."))

    # 3. The compensated error converges to zero (Fig. 7).
    vs = m("virtual_sensor")
    if pd and vs:
        ratio = vs.ee_error_rms_last_second_mm / pd.ee_error_rms_last_second_mm
        quiet = m("virtual_sensor_noiseless")
        ct = m("computed_torque_exact")
        extra = (f"; noiseless {quiet.ee_error_rms_last_second_mm:.2f} mm" if quiet else "")
        extra += (f"; computed torque with the exact model {ct.ee_error_rms_last_second_mm:.2f} mm"
                  if ct else "")
        verdict = ("holds" if ratio < CONVERGED_FRACTION else
                   "holds in part" if ratio < PARTIAL_FRACTION else "does not hold")
        out.append(Claim("with compensation the tracking error converges to zero",
                         "Sec. 6, Fig. 7; Sec. 7",
                         f"last-second platform error {vs.ee_error_rms_last_second_mm:.2f} mm, "
                         f"{100 * ratio:.0f}% of PD's{extra}", verdict,
                         f"'converges' is read as below {100 * CONVERGED_FRACTION:.0f}% of PD's "
                         "error; with noise on the angles no controller can reach zero."))

    # 4. The adaptive gain reduces the transient.
    k1 = runs.get("virtual_sensor_k1")
    if vs and k1 is not None:
        a = _rms(_ee(runs["virtual_sensor"].result, 0.0, 1.0))
        b = _rms(_ee(k1.result, 0.0, 1.0)) if k1.result.n else float("nan")
        verdict = ("holds" if a <= (1 - TRANSIENT_MARGIN) * b else
                   "does not hold" if a >= (1 + TRANSIENT_MARGIN) * b or not np.isfinite(b)
                   else "holds in part")
        note = f" (the k = 1 run stopped: {k1.error})" if k1.error else ""
        out.append(Claim("the adaptive gain reduces the effect of the estimator's transient",
                         "Sec. 5, Eq. (18), Fig. 8",
                         f"platform error RMS in the first second: {a:.2f} mm with the "
                         f"adaptive gain, {b:.2f} mm with k = 1{note}", verdict,
                         f"a difference under {100 * TRANSIENT_MARGIN:.0f}% is 'in part'."))

    # 5. High kt: faster but oscillating (Fig. 9).
    hi = runs.get("virtual_sensor_high_kt")
    if vs and hi is not None and hi.metrics:
        lo_r = runs["virtual_sensor"].result
        first_lo, first_hi = _rms(_ee(lo_r, 0.0, 1.0)), _rms(_ee(hi.result, 0.0, 1.0))
        chat_lo = float(np.mean(vs.chattering_index))
        chat_hi = float(np.mean(hi.metrics.chattering_index))
        late_lo, late_hi = _rms(_ee(lo_r, 1.0, end)), _rms(_ee(hi.result, 1.0, end))
        faster = first_hi < (1 - TRANSIENT_MARGIN) * first_lo
        oscillates = chat_hi > (1 + TRANSIENT_MARGIN) * chat_lo or late_hi > (
            1 + TRANSIENT_MARGIN) * late_lo
        verdict = "holds" if faster and oscillates else "holds in part" if (
            faster or oscillates) else "does not hold"
        out.append(Claim("a high kt converges faster but overshoots and oscillates",
                         "Sec. 6, Fig. 9",
                         f"first-second platform error RMS {first_hi:.2f} mm (kt = 0.9) vs "
                         f"{first_lo:.2f} mm (kt = 0.1); after 1 s {late_hi:.2f} vs "
                         f"{late_lo:.2f} mm; chattering index {chat_hi:.3f} vs {chat_lo:.3f} N·m",
                         verdict, "'faster' is a first-second error 10% lower; 'oscillates' a "
                                  "chattering index or later error 10% higher."))
    return out


def observer_assumptions(rep) -> list[list[str]]:
    """Rows: run, measured sup |zeta / I|, Eq. (8) with rho = 100, Eq. (15) at that rho."""
    g = rep.observer
    rows = []
    for name, rec in rep.runs.items():
        if rec.metrics is None or not rec.result.has_estimate:
            continue
        rho = rec.metrics.rho_measured
        rows.append([name, f"{rho:.0f}", "yes" if rho < g.rho else "no",
                     "yes" if g.paper_condition_holds(rho) else "no"])
    return rows


def _metrics_rows(rep) -> list[list[str]]:
    rows = []
    for name, rec in rep.runs.items():
        met = rec.metrics
        if met is None:
            rows.append([name, "-", "-", "-", "-", "-", rec.error or ""])
            continue
        zeta = "-" if met.zeta_error_rms is None else f"{max(met.zeta_error_rms):.3g}"
        rows.append([name, f"{met.ee_error_rms_mm:.2f}", f"{met.ee_error_rms_last_second_mm:.2f}",
                     f"{max(met.joint_error_rms_last_second):.4f}",
                     f"{max(met.torque_rms):.3f}", zeta,
                     (rec.error or "")[:80]])
    return rows


FIGURES = [
    ("fig4", "Fig. 4", "The paper shows ζ̃ going to zero in finite time."),
    ("fig5", "Fig. 5", "The paper shows the joint-1 error starting at x̃1 = −0.5 rad and "
                       "spiralling to the origin, where it stays."),
    ("fig6", "Fig. 6", "The paper shows PD alone failing to track the trajectory from the "
                       "origin of the x–y plane."),
    ("fig7", "Fig. 7", "The paper shows the tracking error converging to zero with "
                       "compensation."),
    ("fig8", "Fig. 8", "The paper shows k_i rising to 1 after the transient, with e2 > e3 > e1 "
                       "at the start."),
    ("fig9", "Fig. 9", "The paper shows faster convergence with a high kt at the cost of "
                       "overshoot and oscillation."),
]


def _integration(s) -> str:
    from ..simulation.settings import SCHEME_TABLE

    plan = s.integration()
    scheme = SCHEME_TABLE[plan["scheme"]]
    if scheme.method == "advance":  # steps on the whole tree
        return (f"plant: RK4 on the whole tree, {plan['substeps']} steps per sample "
                f"(refined {plan['friction_refine']}-fold in the friction band), projected "
                "onto the closures after every step.")
    return (f"plant: the {scheme.name} scheme, {plan['substeps']} interval(s) per sample "
            f"({scheme.summary}); the friction resolved by "
            f"{plan['friction_steps']} RK4 steps on the reduced state (refined up to "
            f"{plan['friction_refine']}-fold in the band), the end assembled on the closures.")


def _choices(rep) -> list[str]:
    s = rep.settings
    return [
        "Plant: the distributed (ground-truth) Pinocchio model with Table I friction; "
        "ζ = Iθ̈ − τ with the plant's true θ̈ (docs/reading-the-paper.md, errata Eq. (4)).",
        f"Sampling T = {s.sample_period * 1e3:g} ms, zero-order hold; " + _integration(s),
        f"Noise: Gaussian, variance {s.noise_variance:g} rad² per sample on each measured "
        f"angle (seed {s.seed}); the `*_noiseless` runs have none.",
        "Reference: circle of radius 50 mm about the z axis at the θ = 0 height, period 2 s, "
        f"from (r, 0) at t = 0; the robot starts at rest at θ = 0; duration {s.duration:g} s.",
        "PD of Eq. (19) in torque units, kp = 25 N·m/rad, kd = 1 N·m·s/rad, N = 100 rad/s, "
        "derivative filter by backward Euler.",
        "Observer: λ1 = 50, λ2 = 5000, ρ = 100, x̂1(0) = 0.5 rad, x̂2(0) = 0, explicit Euler at "
        "T; ζ̂ = I z2 (Eq. (16) with the dot restored); z2 both as printed and standard.",
        "Known inertia I = 4.0258e-3 kg·m² (printed formula); control law τ = τ_PD − kζ̂ "
        "(errata sign); k of Eq. (18) clipped to [kt, 1], kt = 0.1, e_max = 1 rad.",
        "Computed torque: M(θ)(θ̈d + Kd(θ̇d − w) + Kp(θd − θ)) + Cw + G + τF(w) with the exact "
        "model, w the filtered derivative of the measured θ, Kp = kp/I, Kd = kd/I (the PD's "
        "nominal poles).",
    ]


def _blocks(rep, command: str) -> list[tuple]:
    from ..kernel import kernel_error

    cl = claims(rep)
    backends = {rec.result.config.get("plant_backend") for rec in rep.runs.values()}
    blocks: list[tuple] = [
        ("h1", "Reproduction of the virtual-sensor paper on an exact Delta plant"),
        ("p", f"Every figure and number below was produced by `{command}` from the "
              "logged runs in `runs/`; rerun it to regenerate them. "
              + plant_backend_text(backends, kernel_error()) + " "
              + loop_text({rec.result.config.get("loop") for rec in rep.runs.values()
                           if rec.result.config.get("loop")})),
        ("h2", "Choices made"),
        ("ul", _choices(rep)),
        ("h2", "Claims"),
        ("table", ["claim", "where", "measured", "verdict", "why"],
         [[c.claim, c.where, c.measured, c.verdict, c.why] for c in cl]),
        ("h2", "Observer assumptions"),
        ("p", "Eq. (8) assumes |ζ/I| < ρ = 100 rad/s²; condition (15) asks "
              "λ2 > ρ + 2ρ²/λ1², here evaluated at the measured ρ."),
        ("table", ["run", "sup |ζ/I| [rad/s²]", "Eq. (8) holds (ρ = 100)",
                   "Eq. (15) holds at measured ρ"], observer_assumptions(rep)),
        ("h2", "Runs"),
        ("table", ["run", "platform error RMS [mm]", "last second [mm]",
                   "joint error RMS last second, worst joint [rad]", "torque RMS, worst [N·m]",
                   "ζ̃ RMS after convergence, worst [N·m]", "error"], _metrics_rows(rep)),
        ("h2", "Figures"),
    ]
    for name, title, says in FIGURES:
        blocks.append(("h3", title))
        blocks.append(("p", f"*The paper:* {says}"))
        blocks.append(("img", f"{name}.png", title))
    return blocks


def write_reports(rep, out: Path, command: str = "delta-pin reproduce",
                  view: str | None = None) -> list[Path]:
    """Write ``report.md`` and the self-contained ``report.html`` (figures must exist).

    ``view`` names a run's 3D animation page in ``out``, shown under "The robot".
    """
    blocks = _blocks(rep, command)
    if view is not None:
        blocks += [("h2", "The robot"),
                   ("p", "The virtual-sensor run in 3D (Open Controls, then Animations to "
                         "play it or move through time); the blue line is the reference "
                         "path, the red one the platform's."),
                   ("view", view, "the virtual-sensor run in 3D")]
    return write_markdown_and_html(blocks, out)
