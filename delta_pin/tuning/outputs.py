"""What a tuning writes: ``tuned.toml``, ``trials.csv``, its figures and its report.

``tuned.toml`` is a ``[controllers.<label>]`` fragment: the controller's kind and fixed
parameters, the best tuned ones, and a ``tuned`` sub-table saying where they came from (the
objective with its 95 % confidence interval over the seeds, the hand rule's on the same
seeds, the trial count, the seeds and the sampler's seed). A study takes it with
``include = ["tuned/*.toml"]``; every record then keeps that provenance.
"""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np

from ..reports.document import write_markdown_and_html
from ..reports.figure import save, subplots
from .repeats import RepeatedTuning
from .tuner import TuningResult, feasible, torque_constraint

#: TOML can hold these as they are.
_PLAIN = (bool, int, float, str)


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else "nan"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"{value!r} cannot be written as TOML")


def provenance(result: TuningResult, repeats: RepeatedTuning | None = None
               ) -> dict[str, object]:
    """The ``tuned`` sub-table: where the parameters came from (and the repeats' spread)."""
    plan = result.plan
    best, half = result.best_error_ci()
    hand, hand_half = result.hand_rule_error_ci()
    out: dict[str, object] = {
        "objective": ",".join(plan.objectives), "error_mm": best, "error_ci95_mm": half,
        "hand_rule_error_mm": hand, "hand_rule_error_ci95_mm": hand_half,
        "hand_rule_failure": result.hand_rule_failure or "", "trials": len(result.trials),
        "seeds": list(plan.seeds), "sampler_seed": plan.seed,
        "parameters": [d.name for d in plan.dimensions],
        "source": f"delta-pin tune --controller {plan.label} ({plan.study_name})"}
    if repeats is not None and len(repeats.results) > 1:
        out.update({"repeats": len(repeats.results),
                    "repeat_sampler_seeds": [r.plan.seed for r in repeats.results],
                    "repeat_errors_mm": list(repeats.scores),
                    "repeat_error_sd_mm": repeats.spread()["sd"]})
    return out


def tuned_fragment(result: TuningResult, repeats: RepeatedTuning | None = None) -> str:
    """The ``[controllers.<label>]`` fragment of the best parameters."""
    plan = result.plan
    spec = plan.config.setup.controller(plan.label)
    params = {**dict(spec.params), **result.best_params}
    lines = [f"# Tuned by delta-pin tune on study {plan.config.name!r} "
             f"({plan.config.source or 'built in Python'}).",
             f"[controllers.{plan.label}]", f"type = {_toml_value(spec.kind)}"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in params.items() if isinstance(v, _PLAIN)]
    lines.append("")
    lines.append(f"[controllers.{plan.label}.tuned]")
    lines += [f"{k} = {_toml_value(v)}" for k, v in provenance(result, repeats).items()]
    return "\n".join(lines) + "\n"


def write_trials_csv(result: TuningResult, path: Path) -> Path:
    """One row per trial: number, state, parameters, objectives, per-seed errors, failure."""
    names = [d.name for d in result.plan.dimensions]
    objectives = list(result.plan.objectives)
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["number", "state", *names, *objectives, "errors_mm",
                         "torque_excess", "failure"])
        for t in result.trials:
            values = t.values or [math.nan] * len(objectives)
            writer.writerow([t.number, t.state.name, *(repr(t.params.get(n)) for n in names),
                             *(repr(v) for v in values),
                             " ".join(repr(e) for e in t.user_attrs.get("errors_mm", [])),
                             repr(torque_constraint(t)[0]),
                             t.user_attrs.get("failure") or t.user_attrs.get("over_limit")
                             or ""])
    return path


def _save(fig, ax, out: Path, name: str, caption: str, title: str, legend: bool = True
          ) -> tuple[str, str]:
    """Finish a figure (grid, legend, title), write it as PNG and PDF (``name`` the PNG)."""
    ax.grid(alpha=0.3, which="both")
    if legend:
        ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    save(fig, out, name.removesuffix(".png"), ("png", "pdf"), dpi=110)
    return name, caption


def best_so_far(result: TuningResult):
    """Trial numbers and the lowest error so far among trials within the limit [mm]."""
    import numpy as np

    numbers = np.array([t.number for t in result.trials])
    eligible = np.array([t.values[0] if t.values and not t.user_attrs.get("failure")
                         and feasible(t) else np.inf for t in result.trials])
    return numbers, np.minimum.accumulate(eligible)


def _figures(result: TuningResult, out: Path) -> list[tuple[str, str]]:
    import numpy as np


    plan = result.plan
    figures = []
    numbers = np.array([t.number for t in result.trials])
    errors = np.array([t.values[0] if t.values else np.nan for t in result.trials])
    failed = np.array([bool(t.user_attrs.get("failure")) for t in result.trials])
    over = np.array([not feasible(t) for t in result.trials]) & ~failed
    fine = ~failed & ~over
    fig, ax = subplots(figsize=(8, 4.5))
    ax.semilogy(numbers[fine], errors[fine], "o", ms=4, label="trial")
    if over.any():
        ax.semilogy(numbers[over], errors[over], "^", ms=4, color="tab:orange",
                    label="over the torque limit (not eligible)")
    if failed.any():
        ax.semilogy(numbers[failed], errors[failed], "x", color="tab:red",
                    label="failed (penalty)")
    ax.semilogy(*best_so_far(result), "k-", lw=1.2, drawstyle="steps-post",
                label="best so far (within the limit)")
    if not result.hand_rule_stopped:
        ax.axhline(result.hand_rule.values[0], color="tab:gray", ls=":", label="hand rule")
    ax.set_xlabel("trial")
    ax.set_ylabel("last-second platform error RMS, mean over seeds [mm]")
    figures.append(_save(fig, ax, out, "history.png", "Optimisation history",
                         f"Tuning {plan.label}: {len(plan.seeds)} seeds a trial, TPE"))

    if len(plan.dimensions) > 1 and len(result.trials) >= 4:
        import optuna

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            study = optuna.create_study(directions=["minimize"] * len(plan.objectives))
            study.add_trials([t for t in result.trials if t.values is not None])
            importance = optuna.importance.get_param_importances(
                study, evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
                target=lambda t: t.values[0])
        fig, ax = subplots(figsize=(7, 0.5 * len(importance) + 1.5))
        names = list(importance)
        ax.barh(names[::-1], [importance[n] for n in names][::-1], color="tab:blue")
        ax.set_xlabel("importance for the error (PED-ANOVA, normalised) [-]")
        figures.append(_save(fig, ax, out, "importance.png", "Parameter importance",
                             f"Which of {plan.label}'s parameters matter", legend=False))

    if len(plan.objectives) == 2:
        ok = [t for t in result.trials if t.values and not t.user_attrs.get("failure")]
        fig, ax = subplots(figsize=(7, 5))
        ax.scatter([t.values[0] for t in ok], [t.values[1] for t in ok], s=14, color="0.6",
                   label="trial")
        front = sorted(result.best, key=lambda t: t.values[0])
        ax.plot([t.values[0] for t in front], [t.values[1] for t in front], "o-",
                color="tab:red", label="Pareto front")
        ax.set_xscale("log")
        ax.set_xlabel("last-second platform error RMS [mm]")
        ax.set_ylabel(f"{plan.objectives[1]} (mean over seeds) [N·m]")
        figures.append(_save(fig, ax, out, "pareto.png", "Pareto front",
                             f"{plan.label}: error against {plan.objectives[1]}"))
    return figures


#: One hollow marker shape per repeat of a tuning, in order.
_REPEAT_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def _repeat_figure(repeats: RepeatedTuning, out: Path) -> tuple[str, str]:
    """Each repeat's best-so-far curve on one axis: convergence, and what the seed moves.

    Repeats that find the same values on the same trials draw the same steps: each is
    drawn narrower than the one before it, over it, so the earlier ones show as coloured
    edges, and each marks its improvements with a hollow shape of its own.
    """
    best = repeats.best
    fig, ax = subplots(figsize=(8, 4.5))
    n = len(repeats.results)
    for k, result in enumerate(repeats.results):
        numbers, curve = best_so_far(result)
        improved = np.flatnonzero(np.r_[True, np.diff(curve) < 0])
        ax.semilogy(numbers - numbers[0], curve, lw=1.0 + 1.5 * (n - 1 - k),
                    drawstyle="steps-post", marker=_REPEAT_MARKERS[k % len(_REPEAT_MARKERS)],
                    markevery=list(improved), mfc="none", ms=7,
                    label=f"sampler seed {result.plan.seed}"
                    f"{' (kept)' if result is best else ''}")
    if not best.hand_rule_stopped:
        ax.axhline(best.hand_rule.values[0], color="tab:gray", ls=":", label="hand rule")
    ax.set_xlabel("trials run")
    ax.set_ylabel("best last-second platform error RMS so far [mm]")
    return _save(fig, ax, out, "convergence.png", "Convergence under each sampler seed",
                 f"{best.plan.label}: {len(repeats.results)} repeats of "
                 f"{best.plan.trials} trials")


def _repeat_blocks(repeats: RepeatedTuning, figure: tuple[str, str]) -> list[tuple]:
    spread = repeats.spread()
    names = [d.name for d in repeats.best.plan.dimensions]
    rows = [[str(r.plan.seed), *(f"{x:.3f}" for x in r.best_error_ci()),
             *(f"{r.best_params[n]:.4g}" for n in names),
             "kept" if r is repeats.best else ""] for r in repeats.results]
    return [("h2", "Repeats under other sampler seeds"),
            ("p", f"The same tuning under {len(repeats.results)} sampler seeds: the tuned "
                  f"error is {spread['mean']:.3f} ± {spread['sd']:.3f} mm (mean ± SD over "
                  f"the repeats; {spread['min']:.3f} to {spread['max']:.3f}). The kept "
                  "parameters are the lowest repeat's, whose score is therefore the "
                  "optimistic end of that spread."),
            ("table", ["sampler seed", "tuned error [mm]", "95% CI half-width [mm]", *names,
                       ""], rows),
            ("h3", figure[1]), ("img", *figure)]


def write_tuning(result: TuningResult | RepeatedTuning, out: str | Path,
                 command: str = "delta-pin tune") -> list[Path]:
    """``tuned.toml``, ``trials.csv``, the figures, ``report.md`` and ``report.html``.

    For a :class:`RepeatedTuning`, the kept repeat's, with every repeat's score, their
    spread and ``convergence.png``.
    """
    out = Path(out)
    repeats = result if isinstance(result, RepeatedTuning) else None
    result = repeats.best if repeats else result
    plan = result.plan
    paths = [out / "tuned.toml"]
    paths[0].write_text(tuned_fragment(result, repeats))
    paths.append(write_trials_csv(result, out / "trials.csv"))
    figures = _figures(result, out)
    paths += [out / name for name, _ in figures]
    best, half = result.best_error_ci()
    hand, hand_half = result.hand_rule_error_ci()
    failed = sum(bool(t.user_attrs.get("failure")) for t in result.trials)
    over = sum(not feasible(t) and not t.user_attrs.get("failure") for t in result.trials)
    rows = [[d.name, f"{d.low:g}", f"{d.high:g}", "log" if d.log else "linear", d.unit,
             f"{result.hand_rule.params[d.name]:.4g}", f"{result.best_params[d.name]:.4g}"]
            for d in plan.dimensions]
    blocks: list[tuple] = [
        ("h1", f"Tuning {plan.label} on study '{plan.config.name}'"),
        ("p", f"Written by `{command}`: {len(result.trials)} trials of Optuna's TPE sampler "
              f"(seed {plan.seed}; the first trial is the hand rule), each the study's "
              f"nominal scenario ({plan.config.duration:g} s, noise "
              f"{plan.config.noise_variance:g} rad², path {plan.config.trajectory}) on "
              f"{len(plan.seeds)} noise seeds shared by every trial. Objective: "
              f"{', '.join(plan.objectives)}; {failed} trials failed (a run stopped) and "
              f"scored the penalty; {over} exceeded the motors' torque limit (a constraint "
              "the sampler sees by how far; not eligible as the result)."),
        ("table", ["", "last-second error, mean over seeds [mm]", "95% CI half-width [mm]"],
         [["hand rule", *((f"fails: {result.hand_rule_failure}", "-") if math.isnan(hand)
                          else (f"{hand:.3f}" + (f" (over the limit: {result.hand_rule_failure})"
                                                 if result.hand_rule_failure else ""),
                                f"{hand_half:.3f}"))],
          ["tuned", f"{best:.3f}", f"{half:.3f}"]]),
        ("h2", "Parameters"),
        ("table", ["parameter", "low", "high", "scale", "unit", "hand rule", "tuned"], rows),
    ]
    if len(plan.objectives) == 2:
        blocks += [("h2", "Pareto front"),
                   ("table", ["trial", *plan.objectives, *[d.name for d in plan.dimensions]],
                    [[str(t.number), *(f"{v:.4g}" for v in t.values),
                      *(f"{t.params[d.name]:.4g}" for d in plan.dimensions)]
                     for t in result.best])]
    if repeats and len(repeats.results) > 1:
        figure = _repeat_figure(repeats, out)
        paths.append(out / figure[0])
        blocks += _repeat_blocks(repeats, figure)
    blocks.append(("h2", "Figures"))
    for name, caption in figures:
        blocks += [("h3", caption), ("img", name, caption)]
    paths += write_markdown_and_html(blocks, out, title=f"delta-pin tuning {plan.label}")
    return paths
