"""The friction law inside MuJoCo: a compiled passive-force callback.

MuJoCo has no tanh friction of its own (its ``frictionloss`` is a hard Coulomb term solved
as a constraint), so the Section 6 law enters as a callback. Applied from Python before
each ``mj_step`` it costs nearly as much as the step itself (5.8 us against 7 us here,
``benchmarks/mujoco_friction_cost.py``) and holds the friction over each step, RK4
stages included; a careful MuJoCo user would write it in C. ``_mujoco_friction.c``
(beside this file) is that C: MuJoCo's ``mjcb_passive`` adds the law to ``qfrc_passive``
at every evaluation of the dynamics, so ``mj_step`` may run many steps in one call
(``nstep``), none of them in Python.

The library is compiled with the system C compiler (``$CC``, else ``cc`` or ``gcc``)
against the headers shipped in the ``mujoco`` wheel, cached beside the plant kernel by a
hash of the source, MuJoCo's version and the flags, and checked by the same SHA-256 before
it is loaded (:func:`delta_pin.kernel.build.open_library`). The callback is process-wide:
it acts only on the models registered with it, by address.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import weakref
from pathlib import Path

import numpy as np

from ..console import note
from ..exceptions import KernelUnavailable, ModelError
from ..kernel.build import cache_dir, open_library
from ..robot.parameters import FrictionParameters

SOURCE = Path(__file__).with_name("_mujoco_friction.c")
_FLAGS = ["-O2", "-shared", "-fPIC"]
#: What a build costs, once.
BUILD_ESTIMATE = "about a second, once"
#: What applying the friction from Python costs instead (benchmarks/mujoco_friction_cost.py).
PYTHON_FRICTION_COST = "about 6 us more per MuJoCo step, and the friction held over each step"

_lib: ctypes.CDLL | None = None
_error: str | None = None


def _mujoco_include() -> Path:
    import mujoco

    include = Path(mujoco.__file__).parent / "include"
    if not (include / "mujoco" / "mjdata.h").is_file():
        raise KernelUnavailable(f"MuJoCo's C headers are missing under {include}")
    return include


def library_path() -> Path:
    """The cached callback library's path for this source, MuJoCo version and flags."""
    import mujoco

    key = hashlib.sha256(SOURCE.read_bytes() + mujoco.__version__.encode()
                         + " ".join(_FLAGS).encode()).hexdigest()[:16]
    return cache_dir() / f"mujoco_friction_{key}.so"


def _command(output: Path) -> list[str]:
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise KernelUnavailable("no C compiler (set CC or install gcc)")
    return [compiler, *_FLAGS, f"-I{_mujoco_include()}", str(SOURCE), "-o", str(output), "-lm"]


def _declare(lib: ctypes.CDLL) -> None:
    lib.dp_friction_register.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p,
                                         ctypes.c_void_p]
    lib.dp_friction_register.restype = ctypes.c_int
    lib.dp_friction_forget.argtypes = [ctypes.c_void_p]
    lib.dp_friction_registered.restype = ctypes.c_int


def load_library(announce: bool = True) -> ctypes.CDLL | None:
    """The loaded callback library, building it if needed; None (reason kept) if impossible.

    The first failure in a process is announced on stderr with its reason and what the
    Python fallback costs (unless ``announce`` is False).
    """
    global _lib, _error
    if _lib is not None or _error is not None:
        return _lib
    try:
        _lib = open_library(library_path(), _command, "MuJoCo's friction callback",
                            BUILD_ESTIMATE, _declare, verbose=announce)
        return _lib
    except (KernelUnavailable, OSError, AttributeError) as exc:
        _error = str(exc).strip().splitlines()[0]
    if announce:
        note(f"MuJoCo's compiled friction callback is unavailable ({_error}); the MuJoCo "
             f"plant applies the friction from Python ({PYTHON_FRICTION_COST})")
    return None


def library_error() -> str | None:
    """Why the callback is not used in this process (None when it is, or was not asked)."""
    return _error


class CompiledFriction:
    """One MuJoCo model's friction, registered with the compiled callback.

    Args:
        lib: the library from :func:`load_library`.
        mj_model: the model whose dofs get the friction.
        dofs: MuJoCo dof index of each joint of ``friction``.
        friction: the law's coefficients, one per joint.

    The registration is dropped when this object is collected (the model's address may be
    reused by another model).

    """

    def __init__(self, lib: ctypes.CDLL, mj_model: object, dofs: np.ndarray,
                 friction: FrictionParameters) -> None:
        import mujoco

        self._mujoco = mujoco
        self._callback = lib.dp_friction_passive
        n = len(dofs)
        gammas = np.ascontiguousarray(
            np.concatenate([np.broadcast_to(np.asarray(getattr(friction, f"gamma{k}"),
                                                       dtype=float), (n,))
                            for k in range(1, 7)]))
        dof_array = np.ascontiguousarray(dofs, dtype=np.intc)
        address = mj_model._address  # type: ignore[attr-defined]
        if lib.dp_friction_register(address, n, dof_array.ctypes.data, gammas.ctypes.data):
            raise ModelError("MuJoCo friction callback",
                             f"refused {n} joints (at most 16, and 64 models at once)")
        self._finalizer = weakref.finalize(self, lib.dp_friction_forget, address)

    def install(self) -> None:
        """Make the callback MuJoCo's ``mjcb_passive`` (cheap when it already is).

        Raises:
            ModelError: when another passive callback is installed, rather than replace it
                (``MujocoPlant(friction_in="python")`` leaves it alone).

        """
        current = self._mujoco.get_mjcb_passive()
        if current is self._callback:
            return
        if current is not None:
            raise ModelError("mjcb_passive", f"is already set to {current!r}; use "
                                             "MujocoPlant(friction_in='python') beside it")
        self._mujoco.set_mjcb_passive(self._callback)
