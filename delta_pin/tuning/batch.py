"""Every controller of a study tuned on one budget (``delta-pin compare --tune-first``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..study.config import StudyConfig, parse_config
from .outputs import write_tuning
from .repeats import tune_repeated
from .tuner import TuningError


def tune_all(config: StudyConfig, out: str | Path, trials: int, seeds: int, workers: int = 1,
             progress: bool = True, command: str = "delta-pin compare --tune-first",
             announce=print, repeats: int = 1) -> StudyConfig:
    """Tune every controller of ``config`` with one budget; the study with the tuned gains.

    Each tuning goes to ``OUT/tuning/<label>/`` and its fragment to ``OUT/tuned/<label>.toml``
    (a study file takes them with ``include = ["tuned/*.toml"]``); with ``repeats`` above 1
    each is repeated under that many sampler seeds (:func:`tune_repeated`), the best kept and
    the spread in its fragment. A controller none of whose trials succeeds keeps its own
    parameters, and ``announce`` says so.
    """
    out = Path(out)
    tables = {}
    for label in config.controllers:
        folder = out / "tuning" / label
        try:
            repeated = tune_repeated(config, label, folder, repeats, trials=trials,
                                     seeds=seeds, workers=workers, progress=progress)
        except TuningError as exc:  # this one keeps its own gains; the others go on
            announce(f"not tuned {label}: {exc}; it runs with its own parameters")
            continue
        write_tuning(repeated, folder, command)
        result = repeated.best
        fragment = out / "tuned" / f"{label}.toml"
        fragment.parent.mkdir(parents=True, exist_ok=True)
        fragment.write_text((folder / "tuned.toml").read_text())
        tables.update(tomllib.loads(fragment.read_text())["controllers"])
        best, half = result.best_error_ci()
        spread = repeated.spread()
        over = (f"; over {repeats} sampler seeds {spread['mean']:.3f} ± {spread['sd']:.3f} mm"
                if repeats > 1 else "")
        announce(f"tuned {label}: {best:.3f} ± {half:.3f} mm (hand rule "
                 f"{result.hand_rule_text()}){over}")
    data = dict(config.raw)
    data["controllers"] = {**data.get("controllers", {}), **tables}
    return parse_config(data, config.source)
