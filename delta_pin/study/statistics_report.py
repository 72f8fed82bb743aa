"""The study report's "how sure" section: IQM intervals, performance profiles, P(X < Y).

Reads a :class:`~delta_pin.study.statistics.StudyStatistics`; draws, writes
``statistics.json`` and returns the report's blocks.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..io.files import write_atomically
from ..reports.figure import save, subplots
from .statistics import N_RESAMPLES, StudyStatistics


def _profile_figure(stats: StudyStatistics, colour: dict, style: dict, tolerance_mm: float,
                    out: Path) -> tuple[str, str]:
    fig, ax = subplots(figsize=(9, 5.5))
    for c in stats.controllers:
        ax.plot(stats.thresholds, stats.profiles[c], color=colour[c], lw=1.4, label=c,
                drawstyle="steps-post", **style[c])
    ax.axvline(tolerance_mm, color="k", ls=":", lw=1, label="tolerance")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("error threshold τ: platform error RMS, last second [mm]")
    ax.set_ylabel("share of runs with error ≤ τ [-]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    ax.set_title("Performance profiles: higher and further left is better (stopped runs "
                 "never reach 1)", fontsize=10)
    save(fig, out, "profiles", ("png", "pdf"), dpi=110)
    return "profiles.png", "Performance profiles"


def _improvement_figure(stats: StudyStatistics, out: Path) -> tuple[str, str]:
    names = stats.controllers
    grid = np.full((len(names), len(names)), np.nan)
    for i, x in enumerate(names):
        for j, y in enumerate(names):
            if x != y:
                grid[i, j] = stats.improvement[(x, y)].estimate
    fig, ax = subplots(figsize=(0.55 * len(names) + 4, 0.5 * len(names) + 2.5))
    im = ax.imshow(grid, cmap="PuOr", vmin=0, vmax=1)  # diverging about 0.5, colour-blind safe
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, fontsize=7, rotation=45, ha="right")
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(names, fontsize=7)
    for i in range(len(names)):
        for j in range(len(names)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if abs(grid[i, j] - 0.5) > 0.35 else "black")
    ax.set_xlabel("Y")
    ax.set_ylabel("X")
    fig.colorbar(im, ax=ax, label="P(a run of X has a lower error than one of Y) [-]")
    ax.set_title("Probability of improvement, cell by cell, averaged over cells", fontsize=10)
    save(fig, out, "improvement", ("png", "pdf"), dpi=110)
    return "improvement.png", "Probability of improvement"


def statistics_section(stats: StudyStatistics, colour: dict, style: dict, tolerance_mm: float,
                       out: Path) -> tuple[list[tuple], list[Path]]:
    """The report's blocks and the files written (``statistics.json``, two figures)."""
    out = Path(out)
    paths = [write_atomically(out / "statistics.json",
                              json.dumps(stats.to_json(), indent=1) + "\n")]
    figures = [_profile_figure(stats, colour, style, tolerance_mm, out),
               _improvement_figure(stats, out)]
    paths += [out / name for name, _ in figures]
    ranked = sorted(stats.controllers, key=lambda c: (stats.iqm[c].estimate, c))
    best = ranked[0]
    rows = [[c, stats.iqm[c].text(2), "-" if c == best else
             stats.improvement[(best, c)].text(2)] for c in ranked]
    blocks: list[tuple] = [
        ("h2", "How sure: IQM, performance profiles, probability of improvement"),
        ("p", "As Agarwal et al. (NeurIPS 2021) recommend for many tasks and few runs: the "
              "interquartile mean of every run's error (a stopped run counts as infinite, "
              "so more than a quarter stopped makes it infinite), with a 95% interval by "
              f"stratified bootstrap ({N_RESAMPLES} resamples, the runs resampled within "
              "each cell; an interval only where every cell has two runs or more); and the "
              f"probability that a run of {best} (the lowest IQM) beats a run of each other "
              "controller in the same cell. `statistics.json` has every pair. The "
              "intervals are over the replicates only: the cells are the study's design, "
              "not a sample."),
        ("table", ["controller", "IQM [mm] (95% interval)",
                   f"P({best} beats it) (95% interval)"], rows)]
    for name, caption in figures:
        blocks += [("h3", caption), ("img", name, caption)]
    return blocks, paths

