"""Where a study's runs execute: in this process, a local pool, or a Dask cluster.

- local workers ignore SIGINT (the parent decides) and die with their parent (Linux's
  parent-death signal), so none outlives a parent that was killed;
- at most :data:`IN_FLIGHT_PER_WORKER` tasks per worker are in flight, so the parent never
  holds the whole grid of tasks or futures;
- Dask: the connection fails within :data:`DASK_CONNECT_TIMEOUT_S` with the address, a
  cluster without workers is reported while it waits, and a lost scheduler is
  :class:`ClusterLost`;
- :func:`signals_raise`: within it, SIGINT and SIGTERM raise :class:`Signalled` in the
  parent, which stops the study cleanly.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

from ..console import note
from ..exceptions import ParameterError
from .execution import execute
from .tasks import RunTask

#: Seconds a Dask scheduler has to answer before the study gives up.
DASK_CONNECT_TIMEOUT_S = 5.0
#: Seconds between reminders while a Dask cluster has no workers.
DASK_WORKER_REMINDER_S = 30.0
#: Tasks kept in flight per worker (enough to keep each busy, few enough to stay small).
IN_FLIGHT_PER_WORKER = 2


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


class Signalled(BaseException):
    """Raised in the parent by SIGINT or SIGTERM (not an Exception: nothing swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def signals_raise() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Signalled` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Signalled(signum)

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


def run_local(tasks: Iterator[RunTask], setup, workers: int, cleanup: list) -> Iterator[dict]:
    """Run ``tasks`` here (one worker) or in a pool of ``workers`` processes; yield records."""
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


def run_dask(tasks: Iterator[RunTask], setup, client, address: str, cleanup: list
          ) -> Iterator[dict]:
    """Run ``tasks`` on the Dask cluster of ``client``; yield records as they finish."""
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
    except (Signalled, GeneratorExit):
        raise
    except BaseException as exc:  # the cluster, not a run: execute() records run failures
        raise ClusterLost(f"{type(exc).__name__}: {exc}".strip()) from exc
    finally:
        with contextlib.suppress(Exception):
            client.close()
        if client.close in cleanup:
            cleanup.remove(client.close)


class ClusterLost(Exception):
    """The Dask scheduler or its connection went away."""
