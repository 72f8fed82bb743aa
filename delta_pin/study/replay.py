"""One stored run of a study, simulated again to be looked at.

A study keeps each run's record (its task, spec and metrics), not its samples: a grid of
thousands of runs would fill a disk. Every task is plain data with its own seed, so the
study's ``study.json`` and a run id are enough to run it again, sample for sample; this is
how ``delta-pin animate`` and ``compare --animate`` show a study's run.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..exceptions import DeltaPinError, ParameterError
from ..robot.loading import load_model
from ..simulation.result import SimulationResult
from .config import StudyConfig, parse_config
from .execution import simulate_task
from .tasks import find_task


def stored_study(folder: str | Path, trust_code: bool = False) -> StudyConfig:
    """The study whose runs ``folder`` holds, from its ``study.json``.

    A results folder may come from anyone: the user modules its ``study.json`` names are
    imported only with ``trust_code`` (building one of their controllers otherwise raises
    :class:`~delta_pin.exceptions.ConfigError`); built-in controllers need no import.

    Raises:
        ParameterError: when the folder has no readable ``study.json``.

    """
    path = Path(folder) / "study.json"
    try:
        stored = json.loads(path.read_text())
        raw, source = stored["config"], stored.get("source", "")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ParameterError("study folder", str(folder),
                             f"a folder written by `delta-pin compare`, with a readable "
                             f"study.json ({type(exc).__name__}: {exc})") from None
    return parse_config(raw, source, Path(source).parent if source else None,
                        import_code=trust_code)


def replay(config: StudyConfig, run_id: str):
    """Simulate the run ``run_id`` of ``config`` again; return ``(result, plant model)``.

    A run that stopped early returns what it had logged, with its error.
    """
    task = find_task(config, run_id)
    setup = config.setup
    try:
        return simulate_task(task, setup)
    except DeltaPinError as exc:
        partial = getattr(exc, "partial", None)
        if partial is None or not partial.n:
            raise
        return partial, setup.robot.plant_model(task.payload)


def load_run(run: str | Path, model: str | None = None, trust_code: bool = False):
    """``(result, model, label)`` of a run to look at, as ``delta-pin animate`` takes it.

    ``run`` is a run's saved data (``reproduce``'s ``runs/<name>.npz`` and ``.json``, or
    their stem) or a study's record (``compare``'s ``runs/<id>.json``, simulated again from
    the folder's ``study.json``). ``model`` names a model (:func:`load_model`) to replace a
    saved run's own plant model; a study's robot comes from the study. ``trust_code``
    lets a study's record import the user modules its folder's ``study.json`` names
    (:func:`stored_study`).

    Raises:
        ParameterError: for a path that is neither, a damaged record, or a model given for
            a study's run.

    """
    path = Path(run)
    npz, meta = path.with_suffix(".npz"), path.with_suffix(".json")
    if npz.is_file() and meta.is_file():
        result = SimulationResult.load(path)
        return (result, result.plant_model() if model is None else load_model(model),
                str(result.config.get("label", path.stem)))
    if not meta.is_file():
        raise ParameterError("RUN", str(run), "a run's .npz/.json (reproduce's runs/) or a "
                                              "study record (compare's runs/<id>.json)")
    try:
        record = json.loads(meta.read_text())
        run_id = record["run_id"]
        record["task"]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
        raise ParameterError("RUN", str(run), "a run's .npz/.json or a study record with "
                                              "run_id and task") from None
    if model is not None:
        raise ParameterError("--model", model, "nothing for a study's run (its robot comes "
                                               "from the study)")
    config = stored_study(meta.parent.parent, trust_code)
    result, plant = replay(config, run_id)
    return result, plant, f"{run_id} (study {config.name})"
