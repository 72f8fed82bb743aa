"""The comparison study's results table, figures and report (read-only on the records).

Headline metric: the platform error RMS over the last second of each run [mm], a steady
measure that leaves out the start from rest. Each grid cell (sweep level) has
``replicates`` runs; its mean carries a 95 % Student-t confidence interval.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib.style
import numpy as np

from ..io.files import write_atomically
from ..reports.document import loop_text, plant_backend_text, write_markdown_and_html
from ..reports.figure import save, subplots
from .config import StudyConfig
from .provenance import chain_text, gains_text, override_notes, robot_text, seeds_text
from .statistics import study_statistics
from .statistics_report import statistics_section
from .tasks import RunTask, describe_task, used_optional

HEADLINE = "ee_error_rms_last_second_mm"
# Two-sided 95 % quantiles of Student's t for 1..30 degrees of freedom; 1.96 beyond.
_T95 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
        2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
        2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t95(dof: int) -> float:
    """The two-sided 95 % Student-t quantile for ``dof`` degrees of freedom."""
    return _T95[dof - 1] if 1 <= dof <= len(_T95) else 1.96


@dataclass(frozen=True)
class Cell:
    """One controller at one sweep level, over its replicates."""

    kind: str
    level_index: int
    level: float
    controller: str
    values: tuple[float, ...]
    failures: int
    within: float
    torque_rms: float
    chattering: float

    @property
    def mean(self) -> float:
        """Mean of the headline metric over the runs that finished [mm] (NaN if none)."""
        return float(np.mean(self.values)) if self.values else math.nan

    @property
    def ci(self) -> float:
        """Half-width of the 95 % confidence interval of the mean [mm] (NaN below 2 runs)."""
        n = len(self.values)
        return t95(n - 1) * float(np.std(self.values, ddof=1)) / math.sqrt(n) if n > 1 \
            else math.nan


def cells(records: list[dict], config: StudyConfig) -> list[Cell]:
    """Aggregate the records by (sweep, level, controller)."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        t = r["task"]
        groups.setdefault((t["kind"], t["level_index"], t["level"], t["controller"]),
                          []).append(r)
    out = []
    for (kind, li, level, controller), recs in groups.items():
        ok = [r for r in recs if r["metrics"] is not None and r["error"] is None]
        values = tuple(float(r["metrics"][HEADLINE]) for r in ok)
        within = sum(v <= config.tolerance_mm for v in values) / len(recs)
        torque = float(np.mean([max(r["metrics"]["torque_rms"]) for r in ok])) if ok \
            else math.nan
        chat = float(np.mean([np.mean(r["metrics"]["chattering_index"]) for r in ok])) if ok \
            else math.nan
        out.append(Cell(kind, li, level, controller, values, len(recs) - len(ok), within,
                        torque, chat))
    return out


def _flat(prefix: str, value: object, row: dict) -> None:
    if isinstance(value, list):
        for i, v in enumerate(value):
            row[f"{prefix}_{i + 1}"] = v
    elif isinstance(value, dict):
        for k, v in value.items():
            _flat(f"{prefix}{'_' if prefix else ''}{k}", v, row)
    else:
        row[prefix] = value


def write_results_csv(records: list[dict], path: Path) -> Path:
    """One row per run: every task parameter and metric, and the error.

    No timings, so a rerun with the same seeds writes the same file.
    """
    keep = used_optional([r["task"] for r in records])
    saturation = any("saturated_samples" in r for r in records)  # a study with a limit
    rows = []
    for r in records:
        row = describe_task(RunTask.from_dict(r["task"]), keep)
        _flat("", r["metrics"] or {}, row)
        row["error"] = r["error"] or ""
        row["plant_backend"] = r.get("plant_backend") or ""
        row["loop"] = r.get("loop") or ""
        if saturation:
            row["saturated_samples"] = r.get("saturated_samples", "")
        rows.append(row)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return write_atomically(path, text.getvalue())  # a reader never sees half of it


#: Marker shapes, cycled with the colours so that no two controllers look alike.
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*", "h", "p", "8")


#: Tableau's colour-blind-safe ten (matplotlib's ``tableau-colorblind10`` style).
PALETTE = tuple(matplotlib.style.library["tableau-colorblind10"]["axes.prop_cycle"]
                .by_key()["color"])
#: Line styles that tell apart controllers sharing a colour (the eleventh onwards).
_LINE_STYLES = ("-", "--", ":", "-.")


def controller_colours(controllers: tuple[str, ...]) -> dict[str, str]:
    """One colour per controller, the same in every figure of a report.

    A colour-blind-safe palette of ten; beyond ten the colours repeat with another line
    style (:func:`controller_styles`) and marker.
    """
    return {c: PALETTE[i % len(PALETTE)] for i, c in enumerate(controllers)}


def controller_styles(controllers: tuple[str, ...]) -> dict[str, dict]:
    """The line style that goes with :func:`controller_colours` (solid for the first ten)."""
    return {c: {"ls": _LINE_STYLES[(i // len(PALETTE)) % len(_LINE_STYLES)]}
            for i, c in enumerate(controllers)}


#: A cell's mean gets an interval only from this many finished runs: Student's t at two
#: runs (12.7 standard errors) draws a band that says nothing and swamps a log axis.
MIN_RUNS_FOR_INTERVAL = 3


def _interval(cell: Cell) -> float:
    """A cell's 95% half-width where its runs support one (NaN otherwise)."""
    return cell.ci if len(cell.values) >= MIN_RUNS_FOR_INTERVAL else math.nan


def _sweep_figure(all_cells: list[Cell], config: StudyConfig, sweep, colour: dict,
                  out: Path) -> tuple[str, str]:
    """The headline error of every controller along one axis of the study.

    A continuous factor (a mass error, a period) as lines with 95% bands; a categorical one
    (paths, grid cells) as dots with 95% bars, side by side, no line across categories.
    """
    fig, ax = subplots(figsize=(9, 5.5))
    categorical = bool(sweep.labels)  # trajectories and grid cells: one tick each
    style = controller_styles(config.controllers)
    n = len(config.controllers)
    for k, controller in enumerate(config.controllers):
        cs = sorted((c for c in all_cells if c.kind == sweep.kind
                     and c.controller == controller), key=lambda c: c.level_index)
        mean = np.array([c.mean for c in cs])
        ci = np.array([_interval(c) for c in cs])
        marker = _MARKERS[k % len(_MARKERS)]
        if categorical:
            x = np.array([c.level_index for c in cs]) + 0.7 * ((k + 0.5) / n - 0.5)
            upper = np.where(np.isfinite(ci), ci, 0.0)
            lower = np.minimum(upper, 0.9 * np.nan_to_num(mean))  # above 0 on the log axis
            ax.errorbar(x, mean, yerr=[lower, upper], fmt=marker, color=colour[controller],
                        ms=4, elinewidth=1, capsize=2, label=controller)
            continue
        x = np.array([c.level for c in cs])
        ax.plot(x, mean, marker=marker, color=colour[controller], label=controller, lw=1.2,
                ms=4, **style[controller])
        band = np.isfinite(ci)
        if band.any():
            ax.fill_between(x, np.where(band, np.maximum(mean - ci, 0.1 * mean), np.nan),
                            np.where(band, mean + ci, np.nan), color=colour[controller],
                            alpha=0.12, lw=0)
    ax.axhline(config.tolerance_mm, color="k", ls=":", lw=1, label="tolerance")
    ax.set_yscale("log")
    top = ax.get_ylim()[1]
    for controller in config.controllers:  # cells where every run stopped: an x on top
        for c in all_cells:
            if c.kind == sweep.kind and c.controller == controller and not c.values:
                x = c.level_index if categorical else c.level
                ax.plot([x], [top], "x", color=colour[controller], ms=9, mew=2, clip_on=False)
    if categorical:
        ax.set_xticks(range(len(sweep.levels)))
        ax.set_xticklabels([sweep.label(i) for i in range(len(sweep.levels))],
                           fontsize=7, rotation=20 if sweep.is_grid else 0, ha="right"
                           if sweep.is_grid else "center")
    ax.set_xlabel(sweep.axis_label)
    ax.set_ylabel("platform error RMS, last second [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"Error against {sweep.kind}: mean over {config.replicates} draws, 95% "
                 f"interval where a cell has {MIN_RUNS_FOR_INTERVAL}+ finished runs; x on "
                 "top: every run stopped", fontsize=9)
    name = f"error_{sweep.kind}"
    save(fig, out, name, ("png", "pdf"), dpi=110)
    return f"{name}.png", f"Error against {sweep.kind}"


def _heatmap(all_cells: list[Cell], config: StudyConfig, out: Path) -> tuple[str, str]:
    """The share of runs within tolerance, controller by cell."""
    columns = [(s.kind, i, s.label(i)) for s in config.sweeps for i in range(len(s.levels))]
    grid = np.full((len(config.controllers), len(columns)), np.nan)
    by = {(c.controller, c.kind, c.level_index): c for c in all_cells}
    for i, controller in enumerate(config.controllers):
        for j, (kind, li, _) in enumerate(columns):
            cell = by.get((controller, kind, li))
            grid[i, j] = np.nan if cell is None else cell.within
    fig, ax = subplots(figsize=(max(8, 0.55 * len(columns) + 3),
                                0.45 * len(config.controllers) + 2))
    im = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_yticks(range(len(config.controllers)))
    ax.set_yticklabels(config.controllers, fontsize=8)
    ax.set_xticks(range(len(columns)))
    ax.set_xticklabels([f"{k}\n{text}" for k, _, text in columns], fontsize=7)
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.1f}", ha="center", va="center", fontsize=7,
                        color="white" if abs(grid[i, j] - 0.5) > 0.35 else "black")
    fig.colorbar(im, ax=ax, label=f"share of runs within {config.tolerance_mm:g} mm")
    ax.set_title("Where each controller stays within tolerance", fontsize=10)
    save(fig, out, "heatmap", ("png", "pdf"), dpi=110)
    return "heatmap.png", "Within-tolerance heat map"


def _cost_figure(all_cells: list[Cell], config: StudyConfig, colour: dict, out: Path
                 ) -> tuple[str, str]:
    """What each controller costs: torque RMS against chattering."""
    fig, ax = subplots(figsize=(9, 5.5))
    for k, controller in enumerate(config.controllers):
        cs = [c for c in all_cells if c.controller == controller and np.isfinite(c.torque_rms)]
        if not cs:
            continue
        tq = np.mean([c.torque_rms for c in cs])
        ch = np.mean([c.chattering for c in cs])
        # One marker shape and one colour per controller, named in the legend: labels
        # written beside the points overprint where controllers cost alike.
        ax.scatter(tq, ch, color=colour[controller], marker=_MARKERS[k % len(_MARKERS)],
                   s=60, edgecolors="k", linewidths=0.5, label=controller, zorder=3)
    ax.set_xlabel("torque RMS, worst joint, mean over cells [N·m]")
    ax.set_ylabel("chattering index mean |τk − τk−1| [N·m]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    ax.set_title("What each controller costs in torque and chattering", fontsize=10)
    save(fig, out, "cost", ("png", "pdf"), dpi=110)
    return "cost.png", "Torque and chattering cost"


def _figures(all_cells: list[Cell], config: StudyConfig, out: Path) -> list[tuple[str, str]]:
    """Every figure of the report: one per axis with runs, the heat map, the cost."""
    colour = controller_colours(config.controllers)
    figures = [_sweep_figure(all_cells, config, sweep, colour, out) for sweep in config.sweeps
               if any(c.kind == sweep.kind for c in all_cells)]  # an axis with finished runs
    return figures + [_heatmap(all_cells, config, out),
                      _cost_figure(all_cells, config, colour, out)]


def _mean_text(values: list[float], digits: int) -> str:
    """The mean of the finite ``values``, or "-" when none is (no run finished)."""
    finite = [v for v in values if math.isfinite(v)]
    return f"{np.mean(finite):.{digits}f}" if finite else "-"


def ranking(all_cells: list[Cell], config: StudyConfig) -> list[list[str]]:
    """Controllers ranked by their mean share of runs within tolerance, then median error."""
    rows = []
    for controller in config.controllers:
        cs = [c for c in all_cells if c.controller == controller]
        if not cs:
            continue
        values = [v for c in cs for v in c.values]
        share = float(np.mean([c.within for c in cs]))
        median = float(np.median(values)) if values else math.nan
        worst = max((c.mean for c in cs if c.values), default=math.nan)
        rows.append((-share, median, [controller, f"{share:.2f}", _mean_text([median], 2),
                                      _mean_text([worst], 2), str(sum(c.failures for c in cs)),
                                      _mean_text([c.torque_rms for c in cs], 2),
                                      _mean_text([c.chattering for c in cs], 3)]))
    rows.sort(key=lambda r: (r[0], r[1] if math.isfinite(r[1]) else math.inf))
    return [[str(i + 1)] + r[2] for i, r in enumerate(rows)]


def ranking_summary(records: list[dict], config: StudyConfig, top: int = 5) -> list[str]:
    """The top of the ranking as plain lines, for the end of ``compare``."""
    rank = ranking(cells(records, config), config)
    if not rank:
        return ["no finished runs to rank"]
    lines = [f"ranking (share of runs within {config.tolerance_mm:g} mm, then median "
             "last-second error):"]
    for row in rank[:top]:
        median = (f"median {row[3]} mm" if row[3] != "-"
                  else f"no run finished ({row[5]} stopped early)")
        lines.append(f"  {row[0]:>2}. {row[1]:<28} within {row[2]}, {median}")
    if len(rank) > top:
        lines.append(f"  ... {len(rank) - top} more in the report")
    return lines


def write_study_report(records: list[dict], config: StudyConfig, out: str | Path,
                       command: str = "", planned: int | None = None,
                       view: tuple[str, str] | None = None) -> list[Path]:
    """``results.csv``, the figures, ``report.md`` and ``report.html`` into ``out``.

    ``planned`` is the grid's size; when fewer records are given (a study still running
    or interrupted), the report says how many of them it covers. ``view`` is a run's 3D
    animation in ``out`` and the run's id, shown at the end.
    """
    from ..kernel import kernel_error

    out = Path(out)
    all_cells = cells(records, config)
    paths = [write_results_csv(records, out / "results.csv")]
    figures = _figures(all_cells, config, out)
    paths += [out / name for name, _ in figures]
    rank = ranking(all_cells, config)
    how_sure, stats_paths = statistics_section(
        study_statistics(records, HEADLINE, config.controllers, seed=config.seed),
        controller_colours(config.controllers), controller_styles(config.controllers),
        config.tolerance_mm, out)
    paths += stats_paths
    failed = sum(r["error"] is not None for r in records)
    partial = ([("p", f"**Partial:** {len(records)} of the {planned} planned runs had finished "
                      "when this report was written; cells without runs are left out.")]
               if planned is not None and len(records) < planned else [])
    blocks: list[tuple] = [
        ("h1", f"Comparison study '{config.name}': which controller survives a wrong model?"),
        *partial,
        ("p", f"Written by `{command or 'delta-pin compare'}`: {len(records)} runs "
              f"({failed} stopped early, counted as outside tolerance), "
              f"{config.replicates} Monte Carlo draws per cell (noise seed and mismatch "
              f"jitter), {config.duration:g} s each on the exact distributed plant. "
              f"Headline metric: platform error RMS in the last second; tolerance "
              f"{config.tolerance_mm:g} mm. Every row of `results.csv` is one run. "
              + plant_backend_text({r.get("plant_backend") for r in records
                                    if r.get("plant_backend")}, kernel_error())
              + " " + loop_text({r.get("loop") for r in records if r.get("loop")})),
        ("h2", "Ranking"),
        ("table", ["rank", "controller", "share of runs within tolerance", "median error [mm]",
                   "worst cell mean [mm]", "runs stopped", "torque RMS [N·m]",
                   "chattering [N·m]"], rank),
        *how_sure,
        ("h2", "What was run"),
        ("ul", [robot_text(config), chain_text(config), seeds_text(config),
                *(f"Note: {n}." for n in override_notes(config))]),
        ("h2", "Controllers, their gains and where they came from"),
        ("ul", [gains_text(config, c) for c in config.controllers]),
        ("h2", "Sweeps"),
        ("ul", [f"{s.kind}: {s.axis_label}; levels "
                f"{'; '.join(s.label(i) for i in range(len(s.levels)))}"
                for s in config.sweeps]),
        ("h2", "Cells (mean ± 95% CI) [mm]"),
        ("table", ["sweep", "level", *config.controllers],
         [[s.kind, s.label(i)] + [
             _cell_text(all_cells, c, s.kind, i) for c in config.controllers]
          for s in config.sweeps for i in range(len(s.levels))]),
        ("h2", "Figures"),
    ]
    for name, caption in figures:
        blocks += [("h3", caption), ("img", name, caption)]
    if view is not None:
        page, run_id = view
        blocks += [("h2", f"The robot: run `{run_id}`"),
                   ("p", "Simulated again from its task (Open Controls, then Animations to "
                         "play it); the blue line is the reference path, the red one the "
                         "platform's."),
                   ("view", page, f"run {run_id} in 3D")]
    paths += write_markdown_and_html(blocks, out, title=f"delta-pin study {config.name}")
    return paths


def _cell_text(all_cells: list[Cell], controller: str, kind: str, li: int) -> str:
    for c in all_cells:
        if c.controller == controller and c.kind == kind and c.level_index == li:
            if not c.values:
                return "stopped"
            ci = "" if not math.isfinite(c.ci) else f" ± {c.ci:.2f}"
            stop = f" ({c.failures} stopped)" if c.failures else ""
            return f"{c.mean:.2f}{ci}{stop}"
    return "-"
