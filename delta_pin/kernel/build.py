"""Building, checking and loading the compiled kernel, with a word for every slow or silent step.

``_plant_kernel.cpp`` (beside this file) is compiled with the system C++ compiler (``$CXX``,
else ``g++``) against the headers of the installed ``pin`` and ``cmeel-eigen`` wheels. The
shared library is cached under ``$DELTA_PIN_CACHE`` (default ``~/.cache/delta-pin``) by a
hash of the source, the Pinocchio version and the flags, with a SHA-256 of the library
written beside it at build time. A cached library is loaded only when its checksum matches:
a truncated or overwritten file is rebuilt, never mapped (mapping a truncated library dies
of SIGBUS, which no Python code can catch).

Every step a user would otherwise wait through in silence says so on stderr, once per
process: the build (about a minute, once), a damaged cache being rebuilt, and a fallback to
the Python plant with its reason and its cost. ``delta-pin kernel`` builds and checks the
kernel ahead of time (for images and CI).
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import pinocchio as pin

from ..console import note, run_showing_elapsed
from ..exceptions import KernelUnavailable

SOURCE = Path(__file__).with_name("_plant_kernel.cpp")
#: The files the kernel's source includes: the compiled loop and the C controllers (the
#: same files ``delta-pin export`` copies).
INCLUDED = (Path(__file__).with_name("_compiled_loop.cpp"),
            Path(__file__).parent / "c" / "dp_controllers.h",
            Path(__file__).parent / "c" / "dp_controllers.c")
_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"]
# No -march=native: it changes Eigen's vectorisation and alignment, so the kernel's Eigen
# types would no longer match those compiled into libpinocchio_default (it crashes).
# -O3 rather than -O2: the paper run's kernel time is 8% shorter (the same floats to the bit:
# neither level reorders floating-point arithmetic), for about the same build time and memory.
_FLAGS = ["-O3", "-shared", "-fPIC", "-std=c++17", "-DNDEBUG"]
#: What a fallback to the Python plant costs, as measured by ``delta-pin bench``.
PYTHON_PLANT_SLOWDOWN = "4-5x slower"
#: What a build costs, once (measured on a 2-core machine).
BUILD_ESTIMATE = "about a minute and 2.7 GB of memory, once"

_kernel: ctypes.CDLL | None = None
_kernel_error: str | None = None


def pinocchio_prefix() -> Path:
    """The cmeel prefix that holds the installed Pinocchio's headers and libraries."""
    path = Path(pin.__file__).resolve()
    for parent in path.parents:
        if parent.name == "cmeel.prefix":
            return parent
    raise KernelUnavailable(f"pinocchio at {path} is not inside a cmeel prefix")


def cache_dir() -> Path:
    """Where built kernels are kept: ``$DELTA_PIN_CACHE``, made absolute, or the default.

    Absolute always: ``ctypes`` looks a bare file name up on the loader's path, not in the
    current folder, so ``DELTA_PIN_CACHE=.`` once left every run on the Python plant. An
    empty value means the default (``~/.cache/delta-pin``).
    """
    value = os.environ.get("DELTA_PIN_CACHE", "").strip()
    folder = Path(value).expanduser() if value else Path.home() / ".cache" / "delta-pin"
    return folder.absolute()


def _command(output: Path) -> list[str]:
    prefix = pinocchio_prefix()
    eigen = prefix / "include" / "eigen3"
    if not (prefix / "include" / "pinocchio").is_dir() or not eigen.is_dir():
        raise KernelUnavailable(f"Pinocchio or Eigen headers missing under {prefix}/include "
                                "(install the cmeel-eigen wheel)")
    compiler = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        raise KernelUnavailable("no C++ compiler (set CXX or install g++)")
    return [compiler, *_FLAGS, *_DEFINES, f"-I{prefix / 'include'}", f"-I{eigen}", str(SOURCE),
            "-o", str(output), f"-L{prefix / 'lib'}", "-lpinocchio_default"]


def kernel_path() -> Path:
    """The cached kernel's path for this source, Pinocchio version and flags."""
    key = hashlib.sha256(SOURCE.read_bytes() + b"".join(p.read_bytes() for p in INCLUDED)
                         + pin.__version__.encode()
                         + " ".join(_FLAGS + _DEFINES).encode()).hexdigest()[:16]
    return cache_dir() / f"plant_kernel_{key}.so"


def _checksum_path(target: Path) -> Path:
    return target.with_suffix(".sha256")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def cache_problem(target: Path | None = None) -> str | None:
    """Why the cached kernel at ``target`` must not be loaded, or None when it is sound.

    A library is sound when the checksum written at build time matches its bytes.
    """
    target = target or kernel_path()
    if not target.exists():
        return "not built yet"
    stamp = _checksum_path(target)
    try:
        expected = stamp.read_text().strip()
    except OSError:
        return f"its checksum file {stamp.name} is missing"
    try:
        actual = _digest(target)
    except OSError as exc:
        return f"it cannot be read ({exc.strerror})"
    if actual != expected:
        return (f"its checksum does not match the build's ({target.stat().st_size} bytes; "
                "truncated or overwritten)")
    return None


def _remove(paths: list[Path]) -> None:
    for path in paths:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise KernelUnavailable(f"the damaged cached kernel {path} cannot be removed "
                                    f"({exc.strerror})") from exc


def build_kernel(verbose: bool = True) -> Path:
    """Compile the kernel unless a sound cached build exists; return its path.

    Compiling takes about a minute and 2.7 GB of memory, once; it is announced on stderr
    (unless ``verbose`` is False). A lock file keeps parallel workers from compiling it
    twice. A cached library whose checksum does not match is removed and rebuilt.

    Raises:
        KernelUnavailable: with the reason (no compiler, headers missing, a read-only
            cache, the compiler's message) when the build fails.

    """
    return build_library(kernel_path(), _command, "the plant kernel", BUILD_ESTIMATE, verbose)


def build_library(target: Path, command: Callable[[Path], list[str]], what: str,
                  estimate: str, verbose: bool = True) -> Path:
    """Compile ``command(target)`` into ``target`` unless a sound cached build is there.

    The shared recipe of every library the project compiles (the plant kernel; the MuJoCo
    bench's friction callback): a lock against parallel builds, the compiler's output moved
    into place whole, and a SHA-256 written last, so that a build cut short is rebuilt
    rather than trusted. ``what`` names the library in messages, ``estimate`` what a build
    costs.

    Raises:
        KernelUnavailable: with the reason (no compiler, headers missing, a read-only
            cache, the compiler's message) when the build fails.

    """
    if cache_problem(target) is None:
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        lock = open(target.with_suffix(".lock"), "w")  # noqa: SIM115 (held below)
    except OSError as exc:
        raise KernelUnavailable(f"the cache {target.parent} for {what} is not writable "
                                f"({exc.strerror}; set DELTA_PIN_CACHE to a writable "
                                "folder)") from exc
    with lock:
        _wait_for(lock, what, target, estimate, verbose)
        problem = cache_problem(target)  # another process may have built it meanwhile
        if problem is None:
            return target
        _remove_stale_builds(target)
        if target.exists():
            if verbose:
                note(f"{what}, cached at {target}, is damaged: {problem}; rebuilding it")
            _remove([target, _checksum_path(target)])
        cmd = command(target)
        if verbose:
            note(f"building {what} with {Path(cmd[0]).name} ({estimate}; "
                 f"cached in {target.parent})")
        start = time.perf_counter()
        try:
            with tempfile.TemporaryDirectory(dir=target.parent,
                                             prefix=_build_prefix(target)) as tmp:
                out = Path(tmp) / target.name
                cmd[cmd.index(str(target))] = str(out)
                proc = run_showing_elapsed(cmd, f"building {what}", verbose)
                if proc.returncode != 0:
                    raise KernelUnavailable(
                        f"compiling {what} with {cmd[0]} failed (exit status "
                        f"{proc.returncode})\n{proc.stderr[-2000:]}".rstrip())
                digest = _digest(out)
                os.replace(out, target)
            # The checksum last: a build cut short leaves a library without one, which is
            # rebuilt rather than trusted.
            _checksum_path(target).write_text(digest + "\n")
        except OSError as exc:
            raise KernelUnavailable(f"the cache {target.parent} for {what} is not writable "
                                    f"({exc.strerror}; set DELTA_PIN_CACHE to a writable "
                                    "folder)") from exc
        if verbose:
            note(f"built {what} in {time.perf_counter() - start:.0f} s")
    return target


def _wait_for(lock, what: str, target: Path, estimate: str, verbose: bool) -> None:
    """Take the build lock; if another process holds it, say so while waiting."""
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return
    except BlockingIOError:
        pass
    if verbose:
        note(f"waiting for another process to finish building {what} in {target.parent} "
             f"(it holds {target.with_suffix('.lock').name}; a build takes {estimate})")
    start = time.perf_counter()
    fcntl.flock(lock, fcntl.LOCK_EX)
    if verbose:
        note(f"the other build of {what} ended after {time.perf_counter() - start:.0f} s")


def _build_prefix(target: Path) -> str:
    return f".{target.name}.build-"


def _remove_stale_builds(target: Path) -> None:
    """Remove the temporary folders of builds of ``target`` that were killed (lock held)."""
    for stale in target.parent.glob(_build_prefix(target) + "*"):
        with contextlib.suppress(OSError):
            shutil.rmtree(stale)


def open_library(target: Path, command: Callable[[Path], list[str]], what: str,
                 estimate: str, declare: Callable[[ctypes.CDLL], None],
                 verbose: bool = True) -> ctypes.CDLL:
    """Build ``target`` if needed (:func:`build_library`), verify it, load it, declare it.

    Raises:
        KernelUnavailable: when it cannot be built, or its checksum no longer matches.
        OSError, AttributeError: when it does not load, or lacks a declared symbol.

    """
    path = build_library(target, command, what, estimate, verbose)
    problem = cache_problem(path)
    if problem is not None:  # changed under us since the build: never map it
        raise KernelUnavailable(f"{what}, cached at {path}, is unusable: {problem}")
    lib = ctypes.CDLL(str(path))
    declare(lib)
    return lib


def _declare(lib: ctypes.CDLL) -> None:
    """The kernel's C signatures."""
    p, i, d, lg = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_long
    dp, ip = ctypes.POINTER(d), ctypes.POINTER(i)
    lib.dp_plant_create.restype = p
    lib.dp_plant_create.argtypes = [i, ip, ip, dp, dp, dp, dp, i, ip, dp, ip, dp, ip, dp,
                                    i, dp]
    lib.dp_plant_destroy.argtypes = [p]
    lib.dp_plant_set_rcond_floor.argtypes = [p, d]
    lib.dp_plant_nv.argtypes = [p]
    lib.dp_plant_evaluations.argtypes = [p]
    lib.dp_plant_evaluations.restype = lg
    lib.dp_plant_fine_steps.argtypes = [p]
    lib.dp_plant_fine_steps.restype = lg
    lib.dp_plant_kernel_seconds.argtypes = [p]
    lib.dp_plant_kernel_seconds.restype = d
    lib.dp_plant_acceleration.argtypes = [p, dp, dp, dp, dp]
    lib.dp_plant_advance.argtypes = [p, dp, dp, dp, d, i, i, d, dp, dp]
    lib.dp_plant_advance.restype = i
    lib.dp_plant_advance_multirate.argtypes = [p, dp, dp, dp, dp, dp, dp]
    lib.dp_plant_advance_multirate.restype = i
    lib.dp_plant_bind.argtypes = [p, dp, dp, dp, dp, dp, dp]
    lib.dp_plant_bind_lag.argtypes = [p, dp]
    lib.dp_plant_advance_bound.argtypes = [p]
    lib.dp_plant_advance_bound.restype = i
    lib.dp_plant_time.argtypes = [p, dp, dp, dp, i, i, dp]
    lib.dp_plant_reduced_terms.argtypes = [p, dp, dp, dp, dp, dp, dp]
    lib.dp_plant_reduced_terms.restype = i
    lib.dp_plant_reduced_dynamics.argtypes = [p, dp, dp, dp, dp, dp, dp, dp]
    lib.dp_plant_reduced_dynamics.restype = i
    lib.dp_plant_coriolis_matrix.argtypes = [p, dp, dp, dp, dp, dp, dp]
    lib.dp_plant_coriolis_matrix.restype = i
    lib.dp_plant_time_multirate.argtypes = [p, dp, dp, dp, i, i, dp]
    lib.dp_plant_node.argtypes = [p, dp, dp, i, dp, dp]
    from . import compiled_loop, native_controller

    native_controller.declare(lib)
    compiled_loop.declare(lib)


def load_kernel(announce: bool = True) -> ctypes.CDLL | None:
    """The loaded kernel, building it if needed; None (with the reason kept) if impossible.

    The first failure in a process is announced on stderr with its reason and cost
    (unless ``announce`` is False); later calls return None quietly.
    """
    global _kernel, _kernel_error
    if _kernel is not None or _kernel_error is not None:
        return _kernel
    if os.environ.get("DELTA_PIN_NO_NATIVE"):
        _kernel_error = "disabled by DELTA_PIN_NO_NATIVE"
    else:
        try:
            _kernel = open_library(kernel_path(), _command, "the plant kernel", BUILD_ESTIMATE,
                                   _declare, verbose=announce)
            return _kernel
        except (KernelUnavailable, OSError, AttributeError) as exc:
            _kernel_error = str(exc).strip().splitlines()[0]
    if announce:
        note(f"the compiled plant kernel is unavailable ({_kernel_error}); runs use the "
             f"Python plant, which gives the same results {PYTHON_PLANT_SLOWDOWN} "
             "(`delta-pin kernel` says more)")
    return None


def kernel_status() -> str:
    """'available' or the reason the compiled kernel is not used."""
    return "available" if load_kernel(announce=False) is not None else \
        f"unavailable: {_kernel_error}"


def kernel_error() -> str | None:
    """Why the kernel is not used in this process (None when it is, or was not asked for)."""
    return _kernel_error


def check_kernel() -> tuple[bool, str]:
    """Build the kernel if needed, then load it in a child process; (ok, what was found).

    The child's load is the proof: a library that kills the child (SIGBUS, SIGSEGV) is
    reported, and the caller's process never maps it.
    """
    try:
        path = build_kernel(verbose=True)
    except KernelUnavailable as exc:
        return False, str(exc)
    problem = cache_problem(path)
    if problem is not None:
        return False, f"{path}: {problem}"
    probe = ("import ctypes, sys, pinocchio; lib = ctypes.CDLL(sys.argv[1]); "
             "lib.dp_plant_create")
    proc = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
        return False, f"{path} does not load: {tail}"
    return True, f"{path} (checksum verified, loads in a fresh process)"
