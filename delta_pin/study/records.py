"""A study's folder: its records (one JSON file a run), its writer lock and its study.

Each run's record is written to ``OUT/runs/<run_id>.json`` as soon as it finishes, whole or
not at all (written to a temporary, then renamed), so an interrupted study resumes where
it stopped: records whose task is unchanged are kept, a damaged record is redone. A folder
belongs to the study named in its ``study.json``; one process at a time writes in it.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..controllers.registry import callable_name
from ..exceptions import DeltaPinError, FolderBusy, ParameterError
from ..io.files import open_no_follow, write_atomically
from .config import DEFAULT_SETUP, StudyConfig
from .execution import run_spec
from .tasks import RunTask, iter_tasks, task_dict

LOCK_NAME = ".lock"


def record_path(out: Path, task: RunTask) -> Path:
    """Where the record of ``task`` is kept in ``out``."""
    return out / "runs" / f"{task.run_id}.json"


def read_record(path: Path, task: RunTask, setup=DEFAULT_SETUP) -> tuple[dict | None, str]:
    """The record at ``path`` if it is whole and was made by ``task`` and ``setup``; else why.

    Returns (record, "") or (None, reason): "missing", "damaged" (cut short, not JSON, not
    a record) or "changed" (made by another task, controller, robot or path). A record
    written before records kept their spec (0.3) was made with the default setup.
    """
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None, "missing"
    except (OSError, UnicodeDecodeError):
        return None, "damaged"
    try:
        record = json.loads(text)
    except json.JSONDecodeError:
        return None, "damaged"
    if not isinstance(record, dict) or not {"run_id", "task", "metrics", "error"} <= set(record):
        return None, "damaged"
    if record.get("task") != task_dict(task):
        return None, "changed"
    try:
        expected = run_spec(task, setup)
        made = record["spec"] if "spec" in record else run_spec(task, DEFAULT_SETUP)
    except (DeltaPinError, KeyError):
        return None, "changed"
    if made != json.loads(json.dumps(expected)):
        return None, "changed"
    return record, ""


def existing_records(out: Path, tasks: Iterable[RunTask], setup=DEFAULT_SETUP
                     ) -> dict[str, dict]:
    """Records already in ``out`` whose task is the same as now (the rest are redone)."""
    done = {}
    for task in tasks:
        record, _ = read_record(record_path(out, task), task, setup)
        if record is not None:
            done[task.run_id] = record
    return done


def store(out: Path, record: dict) -> None:
    """Write ``record`` whole or not at all, never through a link (:mod:`delta_pin.io.files`)."""
    write_atomically(out / "runs" / f"{record['run_id']}.json",
                     json.dumps(record, indent=1) + "\n")


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold ``out``'s writer lock, or raise :class:`FolderBusy` naming the holder."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    try:
        fh = open_no_follow(path)
    except OSError:
        if path.is_symlink():
            raise ParameterError("--out", str(out), f"a folder whose {LOCK_NAME} is not a link "
                                 f"(it points to {os.readlink(path)}; remove it)") from None
        raise
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise FolderBusy(f"{out} is in use by another delta-pin process (pid {holder}); "
                             "wait for it to finish, or use another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        yield
    finally:
        fh.close()


def _json_default(value: object) -> object:
    """A callable in a study built in Python (a factory) as its ``module:name``."""
    if callable(value):
        return callable_name(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def study_json(config: StudyConfig, total: int) -> str:
    """The folder's ``study.json``: the study as given, its source and its size."""
    return json.dumps({"config": config.raw, "source": config.source, "runs": total},
                      indent=2, default=_json_default) + "\n"


def check_folder_study(config: StudyConfig, out: Path, overwrite: bool = False) -> None:
    """Refuse ``out`` when it holds another study's records (read only; nothing written).

    A folder belongs to the study named in its ``study.json``. The same study with an edited
    file resumes (records of changed tasks are redone, and the plan says how many); a study
    of another name is refused unless ``overwrite`` is True.

    Raises:
        ParameterError: naming both studies and the way on.

    """
    path = out / "study.json"
    if overwrite or not path.is_file():
        return
    try:
        stored = json.loads(path.read_text())
        other = stored["config"]["study"].get("name") or Path(stored.get("source", "")).stem
        other_source = stored.get("source", "?")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError,
            AttributeError):
        raise ParameterError("--out", str(out), "a folder whose study.json is readable (it is "
                             "damaged); use another --out, or --overwrite") from None
    if other != config.name:
        records = len(list((out / "runs").glob("*.json"))) if (out / "runs").is_dir() else 0
        raise ParameterError("--out", str(out),
                             f"a folder of study {config.name!r} ({config.source}); it holds "
                             f"study {other!r} ({other_source}, {records} records). Use "
                             "another --out, or --overwrite to replace that study's records")


def stored_records(config: StudyConfig, out: str | Path) -> list[dict]:
    """The records already stored in ``out`` for this study, in grid order (no runs)."""
    return list(existing_records(Path(out), iter_tasks(config), config.setup).values())
