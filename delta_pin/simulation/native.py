"""The compiled plant kernel: built on first use against the installed Pinocchio.

``_plant_kernel.cpp`` runs a whole control period in C++, by either scheme: the multirate
one (:mod:`delta_pin.simulation.multirate`: three nodes, each the tree's dynamics projected
on the closures' null space, the friction on the reduced state, the assembly on the
closures) or RK4 on ``constraintDynamics`` with a projection after every step
(:mod:`delta_pin.simulation.plant`). The fine steps the
friction needs then cost no Python call. It is compiled with the system C++ compiler
(``$CXX``, else ``g++``) against the headers of the installed ``pin`` and ``cmeel-eigen``
wheels, cached under ``$DELTA_PIN_CACHE`` (default ``~/.cache/delta-pin``) by a hash of
the source, the Pinocchio version and the flags, and loaded with ctypes after
``import pinocchio`` has loaded ``libpinocchio_default``. When no compiler or headers are
there, :func:`load_kernel` returns None and the simulator uses the Python plant
(:mod:`delta_pin.simulation.plant`), which computes the same thing more slowly; tests hold
the two to round-off.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import DeltaPinError, NonFiniteError, ParameterError
from ..model import DeltaModel
from ..parameters import FrictionParameters
from .plant import PeriodOutcome, require_regular_tree

SOURCE = Path(__file__).with_name("_plant_kernel.cpp")
_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"]
# No -march=native: it changes Eigen's vectorisation and alignment, so the kernel's Eigen
# types would no longer match those compiled into libpinocchio_default (it crashes).
_FLAGS = ["-O2", "-shared", "-fPIC", "-std=c++17", "-DNDEBUG"]
_JOINT_TYPES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2, "JointModelPX": 3,
                "JointModelPY": 4, "JointModelPZ": 5, "JointModelRevoluteUnaligned": 6,
                "JointModelPrismaticUnaligned": 7}
_kernel: ctypes.CDLL | None = None
_kernel_error: str | None = None


class KernelUnavailable(DeltaPinError):
    """The compiled kernel could not be built or loaded; the message says why."""


def pinocchio_prefix() -> Path:
    """The cmeel prefix that holds the installed Pinocchio's headers and libraries."""
    path = Path(pin.__file__).resolve()
    for parent in path.parents:
        if parent.name == "cmeel.prefix":
            return parent
    raise KernelUnavailable(f"pinocchio at {path} is not inside a cmeel prefix")


def cache_dir() -> Path:
    """Where built kernels are kept."""
    return Path(os.environ.get("DELTA_PIN_CACHE", Path.home() / ".cache" / "delta-pin"))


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
    key = hashlib.sha256(SOURCE.read_bytes() + pin.__version__.encode()
                         + " ".join(_FLAGS + _DEFINES).encode()).hexdigest()[:16]
    return cache_dir() / f"plant_kernel_{key}.so"


def build_kernel(verbose: bool = False) -> Path:
    """Compile the kernel unless a cached build exists; return its path.

    Compiling takes about a minute and 2.5 GB of memory, once. A lock file keeps parallel
    workers from compiling it twice.

    Raises:
        KernelUnavailable: with the compiler's message when the build fails.

    """
    target = kernel_path()
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if target.exists():
            return target
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            out = Path(tmp) / target.name
            cmd = _command(out)
            if verbose:
                print("building the plant kernel (about a minute, once):", " ".join(cmd))
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise KernelUnavailable(f"compiling {SOURCE.name} failed:\n{proc.stderr[-2000:]}")
            os.replace(out, target)
    return target


def load_kernel() -> ctypes.CDLL | None:
    """The loaded kernel, building it if needed; None (with the reason kept) if impossible."""
    global _kernel, _kernel_error
    if _kernel is not None or _kernel_error is not None:
        return _kernel
    if os.environ.get("DELTA_PIN_NO_NATIVE"):
        _kernel_error = "disabled by DELTA_PIN_NO_NATIVE"
        return None
    try:
        lib = ctypes.CDLL(str(build_kernel()))
    except (KernelUnavailable, OSError) as exc:
        _kernel_error = str(exc)
        return None
    p, i, d, lg = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_long
    dp, ip = ctypes.POINTER(d), ctypes.POINTER(i)
    lib.dp_plant_create.restype = p
    lib.dp_plant_create.argtypes = [i, ip, ip, dp, dp, dp, dp, i, ip, dp, ip, dp, ip, dp,
                                    i, dp]
    lib.dp_plant_destroy.argtypes = [p]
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
    lib.dp_plant_time.argtypes = [p, dp, dp, dp, i, i, dp]
    lib.dp_plant_reduced_terms.argtypes = [p, dp, dp, dp, dp, dp, dp]
    lib.dp_plant_reduced_terms.restype = i
    lib.dp_plant_time_multirate.argtypes = [p, dp, dp, dp, i, i, dp]
    lib.dp_plant_node.argtypes = [p, dp, dp, i, dp, dp]
    _kernel = lib
    return lib


def kernel_status() -> str:
    """'available' or the reason the compiled kernel is not used."""
    return "available" if load_kernel() is not None else f"unavailable: {_kernel_error}"


def _ptr(a: np.ndarray, ctype: type) -> ctypes.Array:
    return a.ctypes.data_as(ctypes.POINTER(ctype))


def _se3(m: pin.SE3) -> np.ndarray:
    return np.concatenate([m.translation, m.rotation.reshape(-1)])


class NativePlant:
    """The compiled twin of :class:`~delta_pin.simulation.plant.ClosedChainPlant`.

    ``advance`` runs the RK4 scheme and ``advance_multirate`` the multirate one; the
    outcomes' arrays are copies, so the plant's buffers can be reused.

    Raises:
        KernelUnavailable: when the kernel cannot be built or a joint type is unsupported.

    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None) -> None:
        lib = load_kernel()
        if lib is None:
            raise KernelUnavailable(_kernel_error or "unknown reason")
        require_regular_tree(model)
        self.model = model
        self.friction = friction or FrictionParameters()
        m = model.model
        nj = m.njoints
        parents = np.array(m.parents, dtype=np.int32)
        types = np.zeros(nj, dtype=np.int32)
        axes = np.zeros((nj, 3))
        placements = np.zeros((nj, 12))
        inertias = np.zeros((nj, 10))
        for j in range(1, nj):
            joint = m.joints[j]
            name = joint.shortname()
            if name not in _JOINT_TYPES:
                raise KernelUnavailable(f"joint type {name} of {m.names[j]} is not supported")
            types[j] = _JOINT_TYPES[name]
            if "Unaligned" in name:
                axes[j] = joint.extract().axis
            placements[j] = _se3(m.jointPlacements[j])
            ine = m.inertias[j]
            sym = ine.inertia
            inertias[j] = [ine.mass, *ine.lever, sym[0, 0], sym[0, 1], sym[1, 1], sym[0, 2],
                           sym[1, 2], sym[2, 2]]
        cms = model.constraint_models
        j1 = np.array([c.joint1_id for c in cms], dtype=np.int32)
        j2 = np.array([c.joint2_id for c in cms], dtype=np.int32)
        p1 = np.array([_se3(c.joint1_placement) for c in cms])
        p2 = np.array([_se3(c.joint2_placement) for c in cms])
        act = np.asarray(model.idx_act, dtype=np.int32)
        gammas = np.array([getattr(self.friction, f"gamma{k}") for k in range(1, 7)])
        armature = np.ascontiguousarray(m.armature, dtype=float)
        frame = m.frames[model.platform_frame]
        platform_point = np.array(frame.placement.translation, dtype=float)
        self._keep = (parents, types, axes, placements, inertias, armature, j1, p1, j2, p2, act,
                      gammas, platform_point)
        handle = lib.dp_plant_create(nj, _ptr(parents, ctypes.c_int), _ptr(types, ctypes.c_int),
                                     _ptr(axes, ctypes.c_double),
                                     _ptr(placements, ctypes.c_double),
                                     _ptr(inertias, ctypes.c_double),
                                     _ptr(armature, ctypes.c_double), len(cms),
                                     _ptr(j1, ctypes.c_int), _ptr(p1, ctypes.c_double),
                                     _ptr(j2, ctypes.c_int), _ptr(p2, ctypes.c_double),
                                     _ptr(act, ctypes.c_int), _ptr(gammas, ctypes.c_double),
                                     int(frame.parentJoint),
                                     _ptr(platform_point, ctypes.c_double))
        if not handle:
            raise KernelUnavailable("the kernel refused the model")
        self._lib, self._handle = lib, handle
        self._nv = m.nv
        # Buffers the kernel reads and writes, with their pointers made once (a ctypes
        # pointer costs microseconds, as much as a fifth of a period's work).
        self._q, self._v, self._a1 = np.zeros(m.nv), np.zeros(m.nv), np.zeros(m.nv)
        self._tau = np.zeros(3)
        self._info = np.zeros(6)
        self._params, self._params_key = np.zeros(6), None  # the multirate call's scalars
        self._ptrs = tuple(_ptr(a, ctypes.c_double) for a in (self._q, self._v, self._tau,
                                                                self._a1, self._info))
        self._params_ptr = _ptr(self._params, ctypes.c_double)
        self.refined_steps = 0

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle:
            self._lib.dp_plant_destroy(handle)
            self._handle = None

    @property
    def evaluations(self) -> int:
        """Number of dynamics evaluations made so far.

        They are the multirate nodes (either method) and the constraintDynamics calls (the
        rk4 scheme, ``acceleration``).
        """
        return int(self._lib.dp_plant_evaluations(self._handle))

    @property
    def fine_steps(self) -> int:
        """Number of RK4 steps on the reduced state (multirate scheme) made so far."""
        return int(self._lib.dp_plant_fine_steps(self._handle))

    @property
    def kernel_seconds(self) -> float:
        """Seconds spent inside the kernel's period calls so far (either scheme)."""
        return float(self._lib.dp_plant_kernel_seconds(self._handle))

    def time_in_cpp(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n: int = 2000,
                    rounds: int = 7) -> tuple[float, float]:
        """Median seconds per call, timed in C++ side by side.

        Returns (raw constraintDynamics, one plant evaluation: constraintDynamics plus
        friction).
        """
        q, v = np.ascontiguousarray(q, float), np.ascontiguousarray(v, float)
        tau = np.ascontiguousarray(tau, float)
        out = np.zeros(2)
        self._lib.dp_plant_time(self._handle, _ptr(q, ctypes.c_double), _ptr(v, ctypes.c_double),
                                _ptr(tau, ctypes.c_double), n, rounds,
                                _ptr(out, ctypes.c_double))
        return float(out[0]), float(out[1])

    def time_multirate_parts(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                             n: int = 2000, rounds: int = 7) -> dict[str, float]:
        """Median seconds per call of the multirate scheme's parts, timed in C++."""
        q, v = np.ascontiguousarray(q, float), np.ascontiguousarray(v, float)
        tau = np.ascontiguousarray(tau, float)
        out = np.zeros(5)
        self._lib.dp_plant_time_multirate(self._handle, _ptr(q, ctypes.c_double),
                                          _ptr(v, ctypes.c_double), _ptr(tau, ctypes.c_double),
                                          n, rounds, _ptr(out, ctypes.c_double))
        return {"node_s": float(out[0]), "assembly_s": float(out[1]),
                "fine_pass_16_steps_s": float(out[2]), "constraint_dynamics_s": float(out[3]),
                "node_by_constraint_dynamics_s": float(out[4])}

    def node(self, q: np.ndarray, v: np.ndarray, method: str = "null_space"
             ) -> tuple[np.ndarray, np.ndarray]:
        """The multirate node at (q, v): a (nv,) and K (nv, 3), as :class:`.multirate.Node`.

        ``method`` is ``null_space`` (the scheme's: the tree's mass matrix and bias forces from
        one world-frame pass, projected on the closures' null space) or
        ``constraint_dynamics`` (constraintDynamics and three solves, the reference).
        """
        if method not in ("null_space", "constraint_dynamics"):
            raise ParameterError("method", method, "null_space or constraint_dynamics")
        q, v = np.ascontiguousarray(q, float), np.ascontiguousarray(v, float)
        a, k = np.empty(self._nv), np.empty((self._nv, 3))
        self._lib.dp_plant_node(self._handle, _ptr(q, ctypes.c_double), _ptr(v, ctypes.c_double),
                                0 if method == "null_space" else 1, _ptr(a, ctypes.c_double),
                                _ptr(k, ctypes.c_double))
        return a, k

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Tree accelerations under actuated torques ``tau`` minus friction."""
        q, v = np.ascontiguousarray(q, float), np.ascontiguousarray(v, float)
        tau = np.ascontiguousarray(tau, float)
        a = np.empty(self._nv)
        self._lib.dp_plant_acceleration(self._handle, _ptr(q, ctypes.c_double),
                                        _ptr(v, ctypes.c_double), _ptr(tau, ctypes.c_double),
                                        _ptr(a, ctypes.c_double))
        return a

    def advance(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                substeps: int, refine: int = 1, band: float = 3.0) -> PeriodOutcome:
        """One control period, as :meth:`ClosedChainPlant.advance` (same scheme, in C++)."""
        self._q[:], self._v[:], self._tau[:] = q, v, tau
        pq, pv, ptau, pa1, pinfo = self._ptrs
        status = self._lib.dp_plant_advance(self._handle, pq, pv, ptau, period, substeps,
                                            refine, band, pa1, pinfo)
        return self._outcome(status)

    def advance_multirate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                          intervals: int = 1, steps: int = 4, refine: int = 16,
                          band: float = 3.0, resolution: float = 0.5) -> PeriodOutcome:
        """One control period by the multirate scheme (:mod:`.multirate`), in C++."""
        self._q[:], self._v[:], self._tau[:] = q, v, tau
        key = (period, intervals, steps, refine, band, resolution)
        if key != self._params_key:  # a run passes the same scalars every period
            for name, value in (("intervals", intervals), ("steps", steps), ("refine", refine)):
                if not (isinstance(value, int | np.integer) and value >= 1):
                    raise ParameterError(name, value, "an integer >= 1")
            self._params[:] = key
            self._params_key = key
        pq, pv, ptau, pa1, pinfo = self._ptrs
        status = self._lib.dp_plant_advance_multirate(self._handle, pq, pv, ptau,
                                                      self._params_ptr, pa1, pinfo)
        return self._outcome(status)

    def _outcome(self, status: int) -> PeriodOutcome:
        if status != 0:
            raise NonFiniteError("plant state", f"theta={self._q[self.model.idx_act]}")
        residual, rcond, refined, x, y, z = self._info.tolist()  # one conversion, not six
        self.refined_steps += int(refined)
        return PeriodOutcome(self._q.copy(), self._v.copy(), self._a1.copy(), residual, rcond,
                             np.array((x, y, z)))


class ReducedTerms:
    """M(theta) and C(theta, w) w + G(theta) of a :class:`DeltaModel`, in the compiled kernel.

    The same quantities as :meth:`DeltaModel.dynamics` (M and the sum of the other two),
    from one multirate node at the tree assembled on the closures, about 40 times faster;
    the last assembly is the next call's warm start. For controllers that hold a model
    (computed torque).

    Raises:
        KernelUnavailable: when the kernel cannot be built.

    """

    def __init__(self, model: DeltaModel) -> None:
        self._plant = NativePlant(model, FrictionParameters.none())
        self.model = model
        self._started = False
        self._q = np.zeros(model.model.nv)
        self._theta, self._w = np.zeros(3), np.zeros(3)
        self._mass, self._h, self._rcond = np.zeros((3, 3)), np.zeros(3), np.zeros(1)
        self._ptrs = tuple(_ptr(a, ctypes.c_double) for a in (
            self._q, self._theta, self._w, self._mass, self._h, self._rcond))

    def _call(self) -> int:
        return self._plant._lib.dp_plant_reduced_terms(self._plant._handle, *self._ptrs)

    def __call__(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """M (3, 3) [kg m^2] and C theta_dot + G (3,) [N m] at (theta, theta_dot).

        Raises:
            UnreachableError, AssemblyError: from the model, when theta has no assembly.

        """
        self._theta[:], self._w[:] = theta, theta_dot
        if not self._started:  # the first call assembles in Python, with its checks
            self._q[:] = self.model.full_state(theta).q
            self._started = True
        if self._call() != 0:  # far from the last configuration: assemble afresh
            self._q[:] = self.model.full_state(theta).q
            if self._call() != 0:
                raise NonFiniteError("reduced dynamics", f"no closed assembly at theta={theta}")
        return self._mass.copy(), self._h.copy()
