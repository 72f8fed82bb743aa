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
import logging
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future

from ..console import note
from ..exceptions import ParameterError
from .execution import RunTimeout, execute
from .local_pool import LocalPool
from .tasks import RunTask

#: Seconds beyond the connection timeout a handshake may take before the study gives up.
DASK_HANDSHAKE_GRACE_S = 5.0
#: Seconds a Dask scheduler has to answer before the study gives up.
DASK_CONNECT_TIMEOUT_S = 5.0
#: Seconds between reminders while a Dask cluster has no workers.
DASK_WORKER_REMINDER_S = 30.0
#: Tasks kept in flight per worker (enough to keep each busy, few enough to stay small).
IN_FLIGHT_PER_WORKER = 2


class Signalled(BaseException):
    """Raised in the parent by SIGINT or SIGTERM (not an Exception: nothing swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def swallow(signum: int, frame: object) -> None:
    """A signal handler that does nothing (a signal after the one that decided)."""


@contextlib.contextmanager
def signals_raise() -> Iterator[list[int]]:
    """Within the block, SIGINT and SIGTERM raise :class:`Signalled` (main thread only).

    The block receives the list of the signals that arrived: a library that turns the
    :class:`Signalled` into another error of its own (Optuna does, inside its ``tell``)
    leaves the caller a way to know the error came from a signal.
    """
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return

    def handler(signum: int, frame: object) -> None:
        # The first signal decides: a second one close behind it (Ctrl-C twice, INT then
        # TERM) is ignored while the first is handled, and cannot escape as a traceback.
        # A handler that does nothing, not SIG_IGN: a signal already pending when this one
        # runs would find SIG_IGN and make Python print an "ignored due to race
        # condition" traceback.
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, swallow)
        seen.append(signum)
        raise Signalled(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield seen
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


@contextlib.contextmanager
def _alarm(seconds: float | None) -> Iterator[None]:
    """Within the block, raise :class:`RunTimeout` after ``seconds`` (main thread only)."""
    if seconds is None or threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise RunTimeout(f"the run took more than {seconds:g} s (--run-timeout)")

    previous = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_local(tasks: Iterator[RunTask], setup, workers: int, cleanup: list,
              run_timeout: float | None = None) -> Iterator[dict]:
    """Run ``tasks`` here (one worker) or in a pool of ``workers`` processes; yield records.

    A run past ``run_timeout`` [s] is stopped and recorded as timed out; in a pool, a run
    whose worker dies is recorded with the cause (:class:`~.local_pool.LocalPool`), and a
    new worker goes on. ``cleanup`` receives the pool's stop, for the caller to call on a
    signal.
    """
    if workers <= 1:
        for task in tasks:
            with _alarm(run_timeout):
                record = execute(task, setup)
            yield record
        return
    pool = LocalPool(setup, workers, run_timeout)
    cleanup.append(pool.stop)
    try:
        yield from pool.run(tasks)
    finally:
        pool.stop()
        if pool.stop in cleanup:
            cleanup.remove(pool.stop)


def connect_dask(address: str):
    """A Dask client on ``address``, or a one-line error within a few seconds."""
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ParameterError("--scheduler", address, "the dask extra installed: pip install "
                                                     "'delta-pin[dask]'") from exc
    # The client logs its reconnection attempts as errors; the study says what happened.
    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
    # In a thread of its own with a deadline: a server that is not a Dask scheduler (its
    # dashboard, any HTTP server) accepts the connection and never answers the handshake,
    # and Client's own timeout does not cover that; another sends bytes that Dask reads as
    # a frame length of exabytes (MemoryError).
    box: dict = {}

    def connect() -> None:
        try:
            box["client"] = Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
        except BaseException as exc:  # noqa: BLE001 (handed to the caller below)
            box["error"] = exc

    thread = threading.Thread(target=connect, name="dask-connect", daemon=True)
    thread.start()
    thread.join(DASK_CONNECT_TIMEOUT_S + DASK_HANDSHAKE_GRACE_S)
    limit = DASK_CONNECT_TIMEOUT_S + DASK_HANDSHAKE_GRACE_S
    if thread.is_alive():
        raise ParameterError("--scheduler", address,
                             f"the address of a running Dask scheduler; something accepted "
                             f"the connection but did not speak Dask's protocol within "
                             f"{limit:g} s (a dashboard or another server? a scheduler "
                             "listens on tcp://HOST:8786 by default)")
    exc = box.get("error")
    if exc is None:
        return box["client"]
    if isinstance(exc, MemoryError):
        raise ParameterError("--scheduler", address,
                             "the address of a running Dask scheduler; the server there sent "
                             "bytes that are not Dask's protocol (read as a message of "
                             "impossible size)") from None
    if isinstance(exc, OSError | TimeoutError | ValueError | TypeError):
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ParameterError("--scheduler", address,
                             f"the address of a running Dask scheduler; none answered within "
                             f"{DASK_CONNECT_TIMEOUT_S:g} s ({reason[:160]})") from None
    raise exc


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
