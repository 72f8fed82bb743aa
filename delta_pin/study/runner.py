"""Run a study's grid: local processes or a Dask cluster, resumable, failures recorded.

Each run's record is written to ``OUT/runs/<run_id>.json`` as soon as it finishes, so an
interrupted study resumes where it stopped (records whose task is unchanged are kept), and
a run that fails is recorded with its error while the others go on.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

from .config import StudyConfig
from .grid import RunTask, execute, expand


def _record_path(out: Path, task: RunTask) -> Path:
    return out / "runs" / f"{task.run_id}.json"


def existing_records(out: Path, tasks: Iterable[RunTask]) -> dict[str, dict]:
    """Records already in ``out`` whose task is the same as now (the rest are redone)."""
    done = {}
    for task in tasks:
        path = _record_path(out, task)
        if path.is_file():
            try:
                record = json.loads(path.read_text())
            except json.JSONDecodeError:
                continue  # a record cut short by an interruption is redone
            if record.get("task") == json.loads(json.dumps(asdict(task))):
                done[task.run_id] = record
    return done


def _store(out: Path, record: dict) -> None:
    path = out / "runs" / f"{record['run_id']}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    os.replace(tmp, path)  # a record is either whole or absent


def _context() -> multiprocessing.context.BaseContext:
    """Fork on Linux, where it is safe and cheap; spawn elsewhere.

    Forked workers start in milliseconds with Pinocchio and the package already imported.
    Spawning costs about two seconds each, a tenth of the quick study's work.
    """
    if sys.platform.startswith("linux"):
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


def _local(tasks: list[RunTask], workers: int) -> Iterator[dict]:
    if workers <= 1:
        for task in tasks:
            yield execute(task)
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=_context()) as pool:
        futures = [pool.submit(execute, task) for task in tasks]
        for future in as_completed(futures):
            yield future.result()


def _dask(tasks: list[RunTask], address: str) -> Iterator[dict]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RuntimeError("--scheduler needs the dask extra: pip install "
                           "'delta-pin[dask]'") from exc
    with Client(address) as client:
        futures = client.map(execute, tasks, pure=False)
        for future in dask_completed(futures):
            yield future.result()


class _Bar:
    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.done = total, enabled, 0
        self.start = time.perf_counter()

    def step(self, failed: bool) -> None:
        self.done += 1
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        left = elapsed / self.done * (self.total - self.done)
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        mark = " (a run failed; recorded)" if failed else ""
        sys.stderr.write(f"\r[{bar}] {self.done}/{self.total}  {elapsed:6.0f} s, "
                         f"~{left:5.0f} s left{mark}   ")
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def stored_records(config: StudyConfig, out: str | Path) -> list[dict]:
    """The records already stored in ``out`` for this study, in grid order (no runs)."""
    tasks = expand(config)
    done = existing_records(Path(out), tasks)
    return [done[t.run_id] for t in tasks if t.run_id in done]


def run_study(config: StudyConfig, out: str | Path, workers: int = 1,
              scheduler: str | None = None, progress: bool = True) -> list[dict]:
    """Run every task not yet recorded in ``out``; return all records in grid order."""
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    tasks = expand(config)
    records = existing_records(out, tasks)
    todo = [t for t in tasks if t.run_id not in records]
    (out / "study.json").write_text(json.dumps({"config": config.raw, "source": config.source,
                                                "runs": len(tasks)}, indent=2) + "\n")
    bar = _Bar(len(todo), progress)
    stream = _dask(todo, scheduler) if scheduler else _local(todo, workers)
    for record in stream:
        _store(out, record)
        records[record["run_id"]] = record
        bar.step(record["error"] is not None)
    return [records[t.run_id] for t in tasks]
