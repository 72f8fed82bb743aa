"""The validator's figure: the true lumped disturbance against a log's estimate, and the error."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figure import save, subplots

#: The truth drawn wide and dark beneath; the estimate narrow in a contrasting colour on top
#: (Okabe and Ito's colour-blind-safe vermilion), so that where they agree the truth still
#: shows at both edges of the estimate; the error in blue on its own axis.
TRUTH_STYLE = {"color": "black", "lw": 2.2, "alpha": 0.8, "zorder": 1}
ESTIMATE_STYLE = {"color": "#D55E00", "lw": 0.7, "alpha": 0.7, "zorder": 2}
ERROR_STYLE = {"color": "#0072B2", "lw": 0.8}


def plot_zeta(result, path: str | Path, formats: tuple[str, ...] = ("png", "pdf")
              ) -> list[Path]:
    """:func:`zeta_figure` written to ``path``, its suffix replaced by each of ``formats``."""
    path = Path(path)
    return save(zeta_figure(result), path.parent, path.stem, formats, dpi=110)


def zeta_figure(result):
    """Per joint the model's ζ beneath the log's ζ̂, and beneath them ζ̂ − ζ.

    Without an estimate in the log, only ζ. ``result`` is a
    :class:`~delta_pin.analysis.validation.ValidationResult`; it is only read.
    """
    n = result.zeta.shape[1]
    estimate = result.zeta_hat is not None
    rows = 2 * n if estimate else n
    ratios = [3, 1.4] * n if estimate else [1] * n
    fig, axes = subplots(rows, 1, figsize=(9, (2.9 if estimate else 1.9) * n + 1), sharex=True,
                         squeeze=False, gridspec_kw={"height_ratios": ratios})
    axes = axes[:, 0]
    for i in range(n):
        ax = axes[2 * i] if estimate else axes[i]
        ax.plot(result.t, result.zeta[:, i], label="true ζ (model)", **TRUTH_STYLE)
        if estimate:
            ax.plot(result.t, result.zeta_hat[:, i], label="ζ̂ (log)", **ESTIMATE_STYLE)
            error = result.zeta_hat[:, i] - result.zeta[:, i]
            rms = float(np.sqrt(np.mean(error**2)))
            below = axes[2 * i + 1]
            below.plot(result.t, error, label=f"ζ̂ − ζ (RMS {rms:.3g} N·m)", **ERROR_STYLE)
            below.axhline(0.0, color="0.5", lw=0.6)
            below.set_ylabel(f"error {i + 1} [N·m]")
            below.legend(loc="upper right", fontsize=7)
            below.grid(alpha=0.3)
        ax.set_ylabel(f"ζ{i + 1} [N·m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    what = "against the log's estimate, and the estimate's error" if estimate else \
        "(the log has no estimate)"
    fig.suptitle(f"True lumped disturbance {what} "
                 f"(ρ measured {result.summary['rho_measured']:.0f} rad/s²)", fontsize=10)
    return fig
