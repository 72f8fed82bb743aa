"""A whole comparison, as ``delta-pin compare`` runs it: (tune,) run, replay one, report.

:func:`compare_study` is the library call behind the command; each step is a call of its
own (:func:`~delta_pin.study.run_study`, :func:`~delta_pin.study.replay.replay`,
:func:`~delta_pin.study.write_study_report`), and tuning, a layer above, comes in as a
function (``tune_first``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..console import note
from ..exceptions import ParameterError
from ..reports.animation import write_animation
from .config import StudyConfig
from .provenance import override_notes
from .records import check_folder_study, stored_records
from .replay import replay
from .report import write_study_report
from .runner import run_study
from .tasks import count_tasks, find_task


@dataclass(frozen=True)
class Comparison:
    """What a comparison left: the study as run, its records and the files written."""

    config: StudyConfig
    records: list[dict]
    paths: list[Path]


def compare_study(config: StudyConfig, out: str | Path, workers: int = 1,
                  scheduler: str | None = None, progress: bool = True, confirm: bool = False,
                  overwrite: bool = False, report_only: bool = False,
                  animate: str | None = None,
                  tune_first: Callable[[StudyConfig], StudyConfig] | None = None,
                  command: str = "delta-pin compare",
                  run_timeout: float | None = None) -> Comparison:
    """Run (or, with ``report_only``, read) a study in ``out`` and write its report.

    ``animate`` names a run to simulate again and show in 3D in the report; ``tune_first``
    (for instance :func:`delta_pin.tuning.tune_all` with its budget bound) returns the study
    with tuned gains, before any run; ``run_timeout`` is
    :func:`~delta_pin.study.run_study`'s.

    Raises:
        ParameterError: an unknown run id (before any run), or ``report_only`` on a folder
            holding none of the study's runs.

    """
    out = Path(out)
    if animate is not None:  # a wrong id is refused before any run
        find_task(config, animate)
    if tune_first is not None:
        config = tune_first(config)
    for text in override_notes(config):  # said before any run, and again in the report
        note(f"{config.name}: {text}")
    if report_only:
        check_folder_study(config, out)
        records = stored_records(config, out)
        if not records:
            raise ParameterError("--out", str(out), "a folder holding this study's runs")
    else:
        records = run_study(config, out, workers=workers, scheduler=scheduler,
                            progress=progress, confirm=confirm, overwrite=overwrite,
                            run_timeout=run_timeout)
    view = None
    if animate is not None:
        result, model = replay(config, animate)
        page = write_animation(result, model, out / f"animation_{animate}.html",
                               label=f"{animate} (study {config.name})")
        view = (page.name, animate)
    paths = write_study_report(records, config, out, command, planned=count_tasks(config),
                               view=view)
    return Comparison(config, records, paths)
