"""Run a study's grid: local processes or a Dask cluster, resumable, failures recorded.

Each run's record is stored as soon as it finishes (:mod:`.records`), so an interrupted
study resumes where it stopped, and a run that fails is recorded with its error while the
others go on; the runs execute here, in a local pool or on Dask (:mod:`.executors`).

What protects the folder and the user's time:

- one writer per folder: a lock (``OUT/.lock``, holding the writer's process id) is taken
  before anything is written; a second ``compare`` on a busy folder is refused at once;
- a plan before work: the number of runs and an estimate of the time, and plans above
  :data:`CONFIRM_ABOVE` runs need ``confirm=True`` (``--yes``); tasks are generated lazily
  and at most a few per worker are in flight, so the parent never holds the whole grid of
  tasks or futures;
- signals: SIGINT and SIGTERM stop the study cleanly (pending work cancelled, workers
  ended, every finished record kept) with :class:`~delta_pin.exceptions.StudyInterrupted`;
  local workers ignore SIGINT (the parent decides) and die with their parent (Linux's
  parent-death signal), so none outlives a parent that was killed;
- Dask: the connection fails within :data:`DASK_CONNECT_TIMEOUT_S` with the address, a
  cluster without workers is reported while it waits, and a lost scheduler stops the study
  with its records stored.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..console import Progress
from ..exceptions import ParameterError, StudyInterrupted
from ..io.files import write_atomically
from ..kernel import load_kernel
from .config import StudyConfig
from .estimate import PROBE_DURATION_S, measured_real_time_factor
from .execution import check_controllers
from .executors import ClusterLost, Signalled, connect_dask, run_dask, run_local, signals_raise
from .local_pool import default_run_timeout
from .records import (
    check_folder_study,
    folder_lock,
    read_record,
    record_path,
    store,
    study_json,
)
from .tasks import count_tasks, iter_tasks

#: Plans with more runs than this need an explicit confirmation (``--yes``).
CONFIRM_ABOVE = 10_000
#: A guess of the plant's real-time factor where the probe on this machine cannot run
#: (:mod:`.estimate`; ``delta-pin bench`` measured the compiled kernel at 15-30x real time,
#: the Python plant at about 4x).
GUESSED_REAL_TIME_FACTOR = {"native": 15.0, "python": 3.5}


@dataclass(frozen=True)
class Plan:
    """What a study will do in a folder, before it does it."""

    total: int
    stored: int
    damaged: int
    changed: int
    seconds_each: float
    estimate_source: str
    workers: int
    where: str = ""
    run_timeout: float | None = None

    @property
    def to_run(self) -> int:
        """Runs still to do."""
        return self.total - self.stored

    @property
    def seconds(self) -> float:
        """Estimated wall time of what is left [s]."""
        return self.to_run * self.seconds_each / max(self.workers, 1)

    def describe(self) -> str:
        """One line for the user."""
        if self.to_run == 0:
            return f"nothing to run: all {self.total} runs of this study are stored"
        redo = []
        if self.damaged:
            redo.append(f"{self.damaged} damaged records redone")
        if self.changed:
            redo.append(f"{self.changed} records of a changed task redone")
        kept = [f"{self.stored} stored runs kept"] if self.stored else []
        extra = f" ({'; '.join(kept + redo)})" if kept or redo else ""
        where = self.where or f"on {self.workers} worker{'s' if self.workers != 1 else ''}"
        limit = ("; no run timeout" if self.run_timeout is None
                 else f"; a run past {_duration(self.run_timeout, exact=True)} is stopped "
                      "(--run-timeout)")
        return (f"plan: {self.to_run} of {self.total} runs to do {where}{extra}; about "
                f"{_duration(self.seconds)} ({self.seconds_each:.2g} s a run, "
                f"{self.estimate_source}){limit}")


def _duration(seconds: float, exact: bool = False) -> str:
    """A duration in words; ``exact`` keeps a limit below two minutes as given."""
    if seconds < 120:
        return f"{seconds:g} s" if exact else f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def plan_study(config: StudyConfig, out: Path, workers: int, backend: str, where: str = "",
               run_timeout: float | None = None) -> tuple[Plan, dict]:
    """The plan and the records kept (read lazily from the folder, one task at a time).

    ``run_timeout`` None derives the run timeout from the estimate
    (:func:`~.local_pool.default_run_timeout`); 0 sets none; ``where`` other than "" (a
    Dask cluster) has none.
    """
    records: dict[str, dict] = {}
    damaged = changed = 0
    elapsed = []
    for task in iter_tasks(config):
        record, why = read_record(record_path(out, task), task, config.setup)
        if record is not None:
            records[task.run_id] = record
            if isinstance(record.get("elapsed_s"), float):
                elapsed.append(record["elapsed_s"])
        damaged += why == "damaged"
        changed += why == "changed"
    if elapsed:
        each = sorted(elapsed)[len(elapsed) // 2]
        source = f"the median of {len(elapsed)} stored runs"
    else:
        measured = measured_real_time_factor(backend)
        if measured is not None:  # the probe's time holds a run's set-up too
            each = config.duration / measured
            source = (f"{PROBE_DURATION_S:g} s of the paper's scenario under PD measured "
                      f"here at {measured:.3g}x real time on the {backend} plant")
        else:
            rtf = GUESSED_REAL_TIME_FACTOR[backend]
            each = config.duration / rtf + 0.3
            source = f"a guess at {rtf:g}x real time on the {backend} plant"
    if where:  # Dask reschedules and times out on its own terms
        limit = None
    elif run_timeout is None:
        limit = default_run_timeout(each)
    else:
        limit = run_timeout or None
    plan = Plan(count_tasks(config), len(records), damaged, changed, each, source, workers,
                where, limit)
    return plan, records


def run_study(config: StudyConfig, out: str | Path, workers: int = 1,
              scheduler: str | None = None, progress: bool = True,
              confirm: bool = False, announce: Callable[[str], None] | None = None,
              overwrite: bool = False, run_timeout: float | None = None) -> list[dict]:
    """Run every task not yet recorded in ``out``; return all records in grid order.

    Args:
        config: the study.
        out: its folder (created; a lock keeps other writers out while it runs).
        workers: local worker processes (>= 1), unless ``scheduler`` is given.
        scheduler: the address of a Dask scheduler to run on instead.
        progress: show progress on stderr (a bar on a terminal, a few lines in a log).
        confirm: allow a plan of more than :data:`CONFIRM_ABOVE` runs.
        announce: where the plan's line goes (stderr by default).
        overwrite: run in a folder that holds another study's records, replacing them.
        run_timeout: the longest a local run may take [s] before it is stopped and recorded
            as timed out; None: ten times a run's estimate, at least a minute; 0: none.

    Raises:
        ParameterError: for ``workers`` < 1, or a plan too large without ``confirm``.
        FolderBusy: when another process holds the folder.
        ParameterError: when the folder holds another study (see
            :func:`check_folder_study`), before anything is written.
        StudyInterrupted: after SIGINT or SIGTERM, or when the Dask scheduler is lost;
            every finished record is stored and the message says how to resume.

    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("--workers", workers, "an integer >= 1")
    if run_timeout is not None and not (isinstance(run_timeout, int | float)
                                        and math.isfinite(run_timeout) and run_timeout >= 0):
        raise ParameterError("--run-timeout", run_timeout, "a number of seconds >= 0 "
                                                           "(0: no limit)")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("--out", str(out), "a folder (this is a file)")
    total = count_tasks(config)
    if total > CONFIRM_ABOVE and not confirm:
        raise ParameterError("plan", f"{total} runs", f"at most {CONFIRM_ABOVE} runs, or "
                             "--yes to run them all (check the study's sweeps and replicates)")
    check_folder_study(config, out, overwrite)
    check_controllers(config)  # a broken factory is refused before anything is written
    say = announce or (lambda text: print(text, file=sys.stderr, flush=True))
    client = connect_dask(scheduler) if scheduler else None  # before anything is written
    # Build (or find) the kernel once here, not in every worker, and say so if it cannot
    # be had; forked workers inherit the loaded library.
    backend = "native" if load_kernel() is not None else "python"
    try:
        return _run_locked(config, out, workers, scheduler, client, progress, say, backend,
                           total, overwrite, run_timeout)
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()


def _run_locked(config: StudyConfig, out: Path, workers: int, scheduler: str | None, client,
                progress: bool, say: Callable[[str], None], backend: str, total: int,
                overwrite: bool, run_timeout: float | None) -> list[dict]:
    with folder_lock(out):
        # Again under the lock: two studies started together both passed the first check.
        check_folder_study(config, out, overwrite)
        (out / "runs").mkdir(parents=True, exist_ok=True)
        dask_workers = len(client.scheduler_info().get("workers", {})) if client else 0
        plan, records = plan_study(
            config, out, max(dask_workers, 1) if client else workers, backend,
            f"on the Dask cluster at {scheduler} ({dask_workers} workers now)" if client else "",
            run_timeout)
        say(plan.describe())
        write_atomically(out / "study.json", study_json(config, total))
        todo = (t for t in iter_tasks(config) if t.run_id not in records)
        cleanup: list[Callable[[], None]] = []
        stored_now = 0
        with Progress("runs", plan.to_run, progress, unit="run") as bar, signals_raise():
            try:
                stream = (run_dask(todo, config.setup, client, scheduler, cleanup)
                          if client is not None
                          else run_local(todo, config.setup, workers, cleanup,
                                         plan.run_timeout))
                for record in stream:
                    store(out, record)
                    stored_now += 1
                    records[record["run_id"]] = record
                    bar.advance(failed=record["error"] is not None)
            except Signalled as sig:
                for stop in reversed(cleanup):
                    stop()
                name = signal.Signals(sig.signum).name
                raise StudyInterrupted(
                    f"stopped by {name}: {len(records)} of {total} runs are stored in {out} "
                    f"({stored_now} in this session); run the same command again to resume",
                    128 + sig.signum, len(records)) from None
            except ClusterLost as exc:
                for stop in reversed(cleanup):
                    stop()
                reason = " ".join(str(exc).split())[:160]
                raise StudyInterrupted(
                    f"lost the Dask scheduler at {scheduler} ({reason}): "
                    f"{len(records)} of {total} runs are stored in {out}; run the same "
                    "command again to resume", 2, len(records)) from None
    return [records[t.run_id] for t in iter_tasks(config) if t.run_id in records]
