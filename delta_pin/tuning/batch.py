"""Every controller of a study tuned on one budget (``delta-pin compare --tune-first``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..study.config import StudyConfig, parse_config
from .outputs import write_tuning
from .tuner import TuningError, tune


def tune_all(config: StudyConfig, out: str | Path, trials: int, seeds: int, workers: int = 1,
             progress: bool = True, command: str = "delta-pin compare --tune-first",
             announce=print) -> StudyConfig:
    """Tune every controller of ``config`` with one budget; the study with the tuned gains.

    Each tuning goes to ``OUT/tuning/<label>/`` and its fragment to ``OUT/tuned/<label>.toml``
    (a study file takes them with ``include = ["tuned/*.toml"]``). A controller none of whose
    trials succeeds keeps its own parameters, and ``announce`` says so.
    """
    out = Path(out)
    tables = {}
    for label in config.controllers:
        folder = out / "tuning" / label
        try:
            result = tune(config, label, folder, trials=trials, seeds=seeds, workers=workers,
                          progress=progress)
        except TuningError as exc:  # this one keeps its own gains; the others go on
            announce(f"not tuned {label}: {exc}; it runs with its own parameters")
            continue
        write_tuning(result, folder, command)
        fragment = out / "tuned" / f"{label}.toml"
        fragment.parent.mkdir(parents=True, exist_ok=True)
        fragment.write_text((folder / "tuned.toml").read_text())
        tables.update(tomllib.loads(fragment.read_text())["controllers"])
        best, half = result.best_error_ci()
        announce(f"tuned {label}: {best:.3f} ± {half:.3f} mm (hand rule "
                 f"{result.hand_rule_text()})")
    data = dict(config.raw)
    data["controllers"] = {**data.get("controllers", {}), **tables}
    return parse_config(data, config.source)
