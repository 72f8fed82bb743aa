"""Figs. 4-9 of the paper, redrawn from the reproduction's runs (read-only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..controllers.catalogue import HIGH_KT
from ..reports.figure import save, subplots

JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green")


#: Window of the moving average that makes Fig. 4 readable [samples at 1 ms: 20 ms].
FIG4_WINDOW = 20


def _fig4(rep) -> Figure:
    fig, axes = subplots(3, 1, figsize=(9, 7.5), sharex=True)
    kernel = np.ones(FIG4_WINDOW) / FIG4_WINDOW
    for name, label, style, width in (
            ("virtual_sensor_standard_noiseless", "standard z2, no noise", "-", 0.7),
            ("virtual_sensor", "z2 as printed, noise on", ":", 0.9),
            ("virtual_sensor_noiseless", "z2 as printed, no noise", "-", 1.4)):
        rec = rep.runs.get(name)
        if rec is None:
            continue
        r = rec.result
        for i, ax in enumerate(axes):
            err = np.convolve(r.zeta_hat[:, i] - r.zeta[:, i], kernel, mode="same")
            ax.plot(r.t, err, style, lw=width, label=label)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"ζ̂{i + 1} − ζ{i + 1} [N·m]")
        ax.grid(alpha=0.3)
        ax.set_ylim(-1.5, 1.5)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Fig. 4: disturbance estimation error ζ̂ − ζ ({FIG4_WINDOW} ms moving average)\n"
                 "true ζ from the exact plant; raw RMS in the report; y clipped to ±1.5 N·m",
                 fontsize=10)
    return fig


def _fig5(rep) -> Figure:
    fig, ax = subplots(figsize=(6.5, 5.5))
    for name, label in (("virtual_sensor_noiseless", "z2 as printed, no noise"),
                        ("virtual_sensor_standard_noiseless", "standard z2, no noise"),
                        ("virtual_sensor", "z2 as printed, noise on")):
        rec = rep.runs.get(name)
        if rec is None:
            continue
        r = rec.result
        ax.plot(r.theta[:, 0] - r.x1_hat[:, 0], r.theta_dot[:, 0] - r.x2_hat[:, 0], lw=0.7,
                label=label)
    ax.plot([-0.5], [0.0], "ko", label="start (x̃1 = −0.5 rad)")
    ax.set_xlabel("x̃1 = θ1 − x̂1 [rad]")
    ax.set_ylabel("x̃2 = θ̇1 − x̂2 [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 5: observer phase portrait, joint 1", fontsize=10)
    return fig


def _tracking(rep, run: str, title: str) -> Figure:
    """The path in the plane beside the joint errors and, beneath them, the platform's.

    Two axes of their own, not one y axis on each side: radians and millimetres on one
    panel invite reading one curve against the other's scale.
    """
    rec = rep.runs.get(run)
    fig = Figure(figsize=(12, 5.5))
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.25), height_ratios=(1.3, 1))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_e = fig.add_subplot(grid[0, 1])
    ax_p = fig.add_subplot(grid[1, 1], sharex=ax_e)
    if rec is not None:
        r = rec.result
        ax_xy.plot(r.platform_ref[:, 0] * 1e3, r.platform_ref[:, 1] * 1e3, "k--", lw=1,
                   label="reference")
        ax_xy.plot(r.platform[:, 0] * 1e3, r.platform[:, 1] * 1e3, lw=0.8, label="platform")
        ax_xy.plot([r.platform[0, 0] * 1e3], [r.platform[0, 1] * 1e3], "ko", label="start")
        err = r.theta - r.theta_ref
        for i in range(3):
            ax_e.plot(r.t, err[:, i], lw=0.7, color=JOINT_COLOURS[i], label=f"e{i + 1}")
        ee = np.linalg.norm(r.platform - r.platform_ref, axis=1) * 1e3
        ax_p.plot(r.t, ee, color="0.3", lw=0.7, label="|p − p_d|")
        ax_p.legend(loc="upper right", fontsize=8)
        if rec.error:
            ax_e.set_title(f"stopped: {rec.error[:60]}", fontsize=8, color="red")
    ax_xy.set_xlabel("x [mm]")
    ax_xy.set_ylabel("y [mm]")
    ax_xy.set_aspect("equal")
    ax_xy.grid(alpha=0.3)
    # In a corner: the path starts at the origin and runs along the circle.
    ax_xy.legend(fontsize=7, loc="upper left", framealpha=0.9)
    ax_e.set_ylabel("joint error θ − θd [rad]")
    ax_e.grid(alpha=0.3)
    ax_e.legend(loc="upper right", fontsize=8, ncol=3)
    ax_e.tick_params(labelbottom=False)
    ax_p.set_xlabel("time [s]")
    ax_p.set_ylabel("platform error [mm]")
    ax_p.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    return fig


#: Window of the moving average drawn over Fig. 8's gains [samples at 1 ms: 50 ms].
FIG8_WINDOW = 50


def _fig8(rep) -> Figure:
    """Each joint's gain in a panel of its own, one column per kt.

    Under the paper's noise the three k_i jump over the same band sample by sample: on one
    axis they merge into one grey band, and with both kt on shared axes the kt = 0.9 gains
    (>= 0.9 by Eq. (18)'s clip) hide under the kt = 0.1 ones. Raw samples are drawn thin
    and light, their moving average over them; each panel's y axis fits its data.
    """
    runs = [(run, label) for run, label in (("virtual_sensor", "kt = 0.1"),
                                            ("virtual_sensor_high_kt", f"kt = {HIGH_KT:g}"))
            if run in rep.runs]
    columns = max(len(runs), 1)
    fig, axes = subplots(3, columns, figsize=(5.2 * columns, 7.0), sharex=True,
                         squeeze=False)
    kernel = np.ones(FIG8_WINDOW) / FIG8_WINDOW
    for col, (run, label) in enumerate(runs):
        result = rep.runs[run].result
        for i in range(3):
            ax = axes[i, col]
            gain = result.gain[:, i]
            ax.plot(result.t, gain, color=JOINT_COLOURS[i], lw=0.5, alpha=0.35,
                    label=f"k{i + 1}, every sample")
            if result.n > FIG8_WINDOW:
                mean = np.convolve(gain, kernel, mode="valid")
                ax.plot(result.t[FIG8_WINDOW - 1:], mean, color=JOINT_COLOURS[i], lw=1.4,
                        label=f"k{i + 1}, {FIG8_WINDOW} ms mean")
            lo = float(np.nanmin(gain)) if result.n else 0.0
            pad = max(0.05 * (1.0 - lo), 0.005)
            ax.set_ylim(lo - pad, 1.0 + pad)
            ax.set_ylabel(f"k{i + 1} [-]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="lower right")
            if i == 0:
                ax.set_title(f"{label}", fontsize=9, loc="left")
        axes[-1, col].set_xlabel("time [s]")
    fig.suptitle("Fig. 8: tuning gains of Eq. (18), e_max = 1 rad (noise on)", fontsize=10)
    return fig


def paper_figures(rep) -> dict[str, Figure]:
    """Figs. 4-9 drawn from ``rep``'s runs, by file name.

    A run that is absent is left out of its figure.
    """
    return {
        "fig4": _fig4(rep),
        "fig5": _fig5(rep),
        "fig6": _tracking(rep, "pd_only",
                          "Fig. 6: tracking without compensation (PD alone, noise on)"),
        "fig7": _tracking(rep, "virtual_sensor",
                          "Fig. 7: tracking with compensation (virtual sensor as printed, "
                          "kt = 0.1, noise on)"),
        "fig8": _fig8(rep),
        "fig9": _tracking(rep, "virtual_sensor_high_kt",
                          "Fig. 9: compensation with high kt = 0.9 (noise on)"),
    }


def write_paper_figures(rep, out: Path) -> list[Path]:
    """Write fig4 ... fig9 as PNG and PDF into ``out``."""
    paths: list[Path] = []
    for name, fig in paper_figures(rep).items():
        paths += save(fig, out, name, ("png", "pdf"), dpi=120)
    return paths
