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
from .config import StudyConfig, parse_config
from .execution import simulate_task
from .tasks import find_task


def stored_study(folder: str | Path) -> StudyConfig:
    """The study whose runs ``folder`` holds, from its ``study.json``.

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
    return parse_config(raw, source, Path(source).parent if source else None)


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
