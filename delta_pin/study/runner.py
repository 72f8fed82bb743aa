"""Run a study's grid: local processes or a Dask cluster, resumable, failures recorded.

Each run's record is written to ``OUT/runs/<run_id>.json`` as soon as it finishes, so an
interrupted study resumes where it stopped (records whose task is unchanged are kept; a
damaged record is redone), and a run that fails is recorded with its error while the
others go on.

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
import ctypes
import fcntl
import json
import logging
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from ..console import Progress, note
from ..exceptions import DeltaPinError, FolderBusy, ParameterError, StudyInterrupted
from .config import DEFAULT_SETUP, StudyConfig
from .grid import (
    RunTask,
    check_controllers,
    count_tasks,
    execute,
    iter_tasks,
    run_spec,
    task_dict,
)
from .kinds import callable_name

#: Plans with more runs than this need an explicit confirmation (``--yes``).
CONFIRM_ABOVE = 10_000
#: Seconds a Dask scheduler has to answer before the study gives up.
DASK_CONNECT_TIMEOUT_S = 5.0
#: Seconds between reminders while a Dask cluster has no workers.
DASK_WORKER_REMINDER_S = 30.0
#: Tasks kept in flight per worker (enough to keep each busy, few enough to stay small).
IN_FLIGHT_PER_WORKER = 2
#: A guess of the plant's real-time factor before any run of the study has finished:
#: the compiled kernel runs the paper's scenario at about 15-20x real time, the Python
#: plant at about 4x (``delta-pin bench``).
GUESSED_REAL_TIME_FACTOR = {"native": 15.0, "python": 3.5}
LOCK_NAME = ".lock"


def _record_path(out: Path, task: RunTask) -> Path:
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
        record, _ = read_record(_record_path(out, task), task, setup)
        if record is not None:
            done[task.run_id] = record
    return done


def _store(out: Path, record: dict) -> None:
    path = out / "runs" / f"{record['run_id']}.json"
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")  # one writer's own temporary
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    os.replace(tmp, path)  # a record is either whole or absent


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold ``out``'s writer lock, or raise :class:`FolderBusy` naming the holder."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    fh = open(path, "a+")  # noqa: SIM115 (held for the block)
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


def _context() -> multiprocessing.context.BaseContext:
    """Fork on Linux, where it is safe and cheap; spawn elsewhere.

    Forked workers start in milliseconds with Pinocchio and the package already imported.
    Spawning costs about two seconds each, a tenth of the quick study's work.
    """
    if sys.platform.startswith("linux"):
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


_PR_SET_PDEATHSIG = 1


def prepare_worker(parent: int) -> None:
    """Set up a local worker: the parent handles SIGINT; the worker dies with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)


class _Signalled(BaseException):
    """Raised in the parent by SIGINT or SIGTERM (not an Exception: nothing swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`_Signalled` (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise _Signalled(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _bounded(submit: Callable[[RunTask], Future], tasks: Iterator[RunTask], window: int,
             done_of: Callable[[set], tuple[set, set]]) -> Iterator[Future]:
    """Submit ``tasks`` keeping at most ``window`` in flight; yield futures as they finish."""
    pending: set = set()
    for task in tasks:
        pending.add(submit(task))
        if len(pending) >= window:
            finished, pending = done_of(pending)
            yield from finished
    while pending:
        finished, pending = done_of(pending)
        yield from finished


def _local(tasks: Iterator[RunTask], setup, workers: int, cleanup: list) -> Iterator[dict]:
    if workers <= 1:
        for task in tasks:
            yield execute(task, setup)
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_context(),
                               initializer=prepare_worker, initargs=(os.getpid(),))

    def stop() -> None:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.kill()
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(5)

    cleanup.append(stop)
    for future in _bounded(lambda t: pool.submit(execute, t, setup), tasks,
                           IN_FLIGHT_PER_WORKER * workers,
                           lambda pending: wait(pending, return_when=FIRST_COMPLETED)):
        yield future.result()
    pool.shutdown(wait=True)
    cleanup.remove(stop)


def connect_dask(address: str):
    """A Dask client on ``address``, or a one-line error within a few seconds."""
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ParameterError("--scheduler", address, "the dask extra installed: pip install "
                                                     "'delta-pin[dask]'") from exc
    # The client logs its reconnection attempts as errors; the study says what happened.
    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ParameterError("--scheduler", address,
                             f"the address of a running Dask scheduler; none answered within "
                             f"{DASK_CONNECT_TIMEOUT_S:g} s ({reason[:160]})") from None


def _wait_for_dask_workers(client, address: str) -> None:
    start = time.perf_counter()
    while not client.scheduler_info().get("workers"):
        note(f"waiting for Dask workers to join the scheduler at {address} "
             f"({time.perf_counter() - start:.0f} s so far; start one with "
             f"`dask worker {address}`)", once=False)
        try:
            client.wait_for_workers(1, timeout=DASK_WORKER_REMINDER_S)
        except (TimeoutError, OSError):
            continue


def _ship_user_modules(setup) -> None:
    """Let users' controller modules travel by value: Dask workers need not import them."""
    import cloudpickle

    for spec in setup.controllers:
        module = getattr(spec.factory, "__module__", None)
        if module and module != "__main__" and not module.startswith("delta_pin") \
                and module in sys.modules:
            cloudpickle.register_pickle_by_value(sys.modules[module])


def _dask(tasks: Iterator[RunTask], setup, client, address: str, cleanup: list
          ) -> Iterator[dict]:
    from dask.distributed import wait as dask_wait

    cleanup.append(client.close)
    _ship_user_modules(setup)
    _wait_for_dask_workers(client, address)
    window = IN_FLIGHT_PER_WORKER * max(len(client.scheduler_info()["workers"]), 1)
    try:
        for future in _bounded(lambda t: client.submit(execute, t, setup, pure=False), tasks,
                               window, lambda pending: dask_wait(
                                   pending, return_when="FIRST_COMPLETED")):
            yield future.result()
    except (_Signalled, GeneratorExit):
        raise
    except BaseException as exc:  # the cluster, not a run: execute() records run failures
        raise _ClusterLost(f"{type(exc).__name__}: {exc}".strip()) from exc
    finally:
        with contextlib.suppress(Exception):
            client.close()
        if client.close in cleanup:
            cleanup.remove(client.close)


class _ClusterLost(Exception):
    """The Dask scheduler or its connection went away."""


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
        return (f"plan: {self.to_run} of {self.total} runs to do {where}{extra}; about "
                f"{_duration(self.seconds)} ({self.seconds_each:.2g} s a run, "
                f"{self.estimate_source})")


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def plan_study(config: StudyConfig, out: Path, workers: int, backend: str, where: str = ""
               ) -> tuple[Plan, dict]:
    """The plan and the records kept (read lazily from the folder, one task at a time)."""
    records: dict[str, dict] = {}
    damaged = changed = 0
    elapsed = []
    for task in iter_tasks(config):
        record, why = read_record(_record_path(out, task), task, config.setup)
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
        rtf = GUESSED_REAL_TIME_FACTOR[backend]
        each = config.duration / rtf + 0.3
        source = f"a guess at {rtf:g}x real time on the {backend} plant"
    plan = Plan(count_tasks(config), len(records), damaged, changed, each, source, workers,
                where)
    return plan, records


def _json_default(value: object) -> object:
    """A callable in a study built in Python (a factory) as its ``module:name``."""
    if callable(value):
        return callable_name(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def _study_json(config: StudyConfig, total: int) -> str:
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


def run_study(config: StudyConfig, out: str | Path, workers: int = 1,
              scheduler: str | None = None, progress: bool = True,
              confirm: bool = False, announce: Callable[[str], None] | None = None,
              overwrite: bool = False) -> list[dict]:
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

    Raises:
        ParameterError: for ``workers`` < 1, or a plan too large without ``confirm``.
        FolderBusy: when another process holds the folder.
        ParameterError: when the folder holds another study (see
            :func:`check_folder_study`), before anything is written.
        StudyInterrupted: after SIGINT or SIGTERM, or when the Dask scheduler is lost;
            every finished record is stored and the message says how to resume.

    """
    from ..kernel import load_kernel

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("--workers", workers, "an integer >= 1")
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
                           total)
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()


def _run_locked(config: StudyConfig, out: Path, workers: int, scheduler: str | None, client,
                progress: bool, say: Callable[[str], None], backend: str, total: int
                ) -> list[dict]:
    with folder_lock(out):
        (out / "runs").mkdir(parents=True, exist_ok=True)
        dask_workers = len(client.scheduler_info().get("workers", {})) if client else 0
        plan, records = plan_study(
            config, out, max(dask_workers, 1) if client else workers, backend,
            f"on the Dask cluster at {scheduler} ({dask_workers} workers now)" if client else "")
        say(plan.describe())
        (out / "study.json").write_text(_study_json(config, total))
        todo = (t for t in iter_tasks(config) if t.run_id not in records)
        cleanup: list[Callable[[], None]] = []
        stored_now = 0
        with Progress("runs", plan.to_run, progress, unit="run") as bar, _signals_raise():
            try:
                stream = (_dask(todo, config.setup, client, scheduler, cleanup)
                          if client is not None else _local(todo, config.setup, workers, cleanup))
                for record in stream:
                    _store(out, record)
                    stored_now += 1
                    records[record["run_id"]] = record
                    bar.advance(failed=record["error"] is not None)
            except _Signalled as sig:
                for stop in reversed(cleanup):
                    stop()
                name = signal.Signals(sig.signum).name
                raise StudyInterrupted(
                    f"stopped by {name}: {len(records)} of {total} runs are stored in {out} "
                    f"({stored_now} in this session); run the same command again to resume",
                    128 + sig.signum, len(records)) from None
            except _ClusterLost as exc:
                for stop in reversed(cleanup):
                    stop()
                reason = " ".join(str(exc).split())[:160]
                raise StudyInterrupted(
                    f"lost the Dask scheduler at {scheduler} ({reason}): "
                    f"{len(records)} of {total} runs are stored in {out}; run the same "
                    "command again to resume", 2, len(records)) from None
    return [records[t.run_id] for t in iter_tasks(config) if t.run_id in records]
