"""The validator's figure: the true lumped disturbance against a log's estimate."""

from __future__ import annotations

from pathlib import Path

from .figure import subplots


def plot_zeta(result, path: str | Path) -> Path:
    """One panel per joint: the model's zeta and, where the log has one, its zeta_hat.

    ``result`` is a :class:`~delta_pin.analysis.validation.ValidationResult`; it is only read.
    """
    n = result.zeta.shape[1]
    fig, axes = subplots(n, 1, figsize=(9, 1.9 * n + 1), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(result.t, result.zeta[:, i], lw=0.9, label="true ζ (model)")
        if result.zeta_hat is not None:
            ax.plot(result.t, result.zeta_hat[:, i], lw=0.6, alpha=0.8, label="ζ̂ (log)")
        ax.set_ylabel(f"ζ{i + 1} [N·m]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"True lumped disturbance against the log's estimate "
                 f"(ρ measured {result.summary['rho_measured']:.0f} rad/s²)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
