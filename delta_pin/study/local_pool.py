"""A pool of local worker processes that survives its workers: deaths and hangs are runs.

Each worker is a process of its own with a pipe to the parent; the parent knows which
task each one runs and since when. A worker that dies while running a task (a controller
calling ``os._exit``, a segfault in a user's extension, the OOM killer) leaves that task
recorded as failed with the cause, its exit status or the signal that killed it; a task
that runs past the run timeout has its worker killed and is recorded as timed out. Either
way a new worker takes the dead one's place and the study goes on.

Workers ignore SIGINT (the parent decides), die with their parent (Linux's parent-death
signal), and start with the study's setup already loaded (forked on Linux).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Iterator
from multiprocessing.connection import wait

from .execution import execute, failed_record
from .tasks import RunTask

_PR_SET_PDEATHSIG = 1


def _context() -> multiprocessing.context.BaseContext:
    """Fork on Linux, where it is safe and cheap; spawn elsewhere.

    Forked workers start in milliseconds with Pinocchio and the package already imported.
    Spawning costs about two seconds each, a tenth of the quick study's work.
    """
    if sys.platform.startswith("linux"):
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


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


def _worker_main(connection, setup, parent: int) -> None:
    """A worker's life: run each task the parent sends, send back its record."""
    prepare_worker(parent)
    while True:
        try:
            task = connection.recv()
        except EOFError:  # the parent closed the pipe: the study is over
            return
        if task is None:
            return
        connection.send(execute(task, setup))


def death_cause(exitcode: int | None) -> str:
    """What ended a worker, in words: the signal that killed it, or its exit status."""
    if exitcode is None:
        return "it stopped answering"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"it was killed by {name}"
    return f"it exited with status {exitcode}"


class _Worker:
    """One worker process, its pipe, and the task it runs (with when it started)."""

    def __init__(self, context, setup) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, setup, os.getpid()),
                                       daemon=True)
        self.process.start()
        child.close()
        self.task: RunTask | None = None
        self.started = 0.0

    def give(self, task: RunTask) -> None:
        self.connection.send(task)
        self.task, self.started = task, time.monotonic()

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.process.kill()
        with contextlib.suppress(Exception):
            self.process.join(5)
        with contextlib.suppress(Exception):
            self.connection.close()


class LocalPool:
    """``workers`` processes running a study's tasks; see the module docstring.

    Args:
        setup: the study's setup (robot, controllers, paths), loaded in every worker.
        workers: the number of processes (>= 1).
        run_timeout: the longest a run may take [s]; None: no limit.

    """

    def __init__(self, setup, workers: int, run_timeout: float | None = None) -> None:
        self.setup, self.run_timeout = setup, run_timeout
        self._context = _context()
        self._workers = [_Worker(self._context, setup) for _ in range(workers)]

    def stop(self) -> None:
        """End every worker now (a signal, the end of the study)."""
        for worker in self._workers:
            worker.kill()
        self._workers = []

    def run(self, tasks: Iterator[RunTask]) -> Iterator[dict]:
        """Run ``tasks``; yield each record as it comes (a failed worker's task's too)."""
        tasks = iter(tasks)
        pending = True
        while True:
            for worker in self._workers:
                if worker.task is None and pending:
                    task = next(tasks, None)
                    if task is None:
                        pending = False
                    else:
                        worker.give(task)
            busy = [w for w in self._workers if w.task is not None]
            if not busy:
                return
            yield from self._collect(busy)

    def _collect(self, busy: list[_Worker]) -> Iterator[dict]:
        """Wait for a record, a death or a timeout among ``busy``; yield what came."""
        handles = {w.connection: w for w in busy} | {w.process.sentinel: w for w in busy}
        ready = wait(list(handles), timeout=self._wait_time(busy))
        done: set[int] = set()
        for handle in ready:
            worker = handles[handle]
            if id(worker) in done:
                continue
            if handle is worker.connection:
                try:
                    record = worker.connection.recv()
                except (EOFError, OSError):  # it died while sending: its sentinel says so
                    continue
                worker.task = None
                done.add(id(worker))
                yield record
        for worker in busy:
            if id(worker) in done or worker.task is None:
                continue
            if not worker.process.is_alive():
                worker.process.join()
                yield self._replace(worker, f"the run's worker died: "
                                            f"{death_cause(worker.process.exitcode)}")
            elif (self.run_timeout is not None
                  and time.monotonic() - worker.started > self.run_timeout):
                yield self._replace(worker, f"RunTimeout: the run took more than "
                                            f"{self.run_timeout:g} s (--run-timeout); its "
                                            "worker was stopped")

    def _wait_time(self, busy: list[_Worker]) -> float | None:
        if self.run_timeout is None:
            return None
        now = time.monotonic()
        return max(0.0, min(self.run_timeout - (now - w.started) for w in busy)) + 0.01

    def _replace(self, worker: _Worker, error: str) -> dict:
        """Record ``worker``'s task as failed, and put a fresh worker in its place."""
        task, elapsed = worker.task, time.monotonic() - worker.started
        worker.kill()
        self._workers[self._workers.index(worker)] = _Worker(self._context, self.setup)
        return failed_record(task, self.setup, error, elapsed)


def default_run_timeout(seconds_each: float) -> float:
    """The run timeout a plan states when none is given [s].

    Ten times a run's estimate, and at least a minute: the estimate is a median, a slow
    host or a stiff run may take a few times more, and a hung run never ends.
    """
    return max(60.0, 10.0 * seconds_each) if math.isfinite(seconds_each) else 600.0
