"""The compiled twin of the closed-chain plant, on :mod:`delta_pin.kernel`.

``_plant_kernel.cpp`` (in :mod:`delta_pin.kernel`) runs a whole control period in C++, by
either scheme: the multirate one (:mod:`delta_pin.simulation.multirate`: three nodes, each
the tree's dynamics projected on the closures' null space, the friction on the reduced
state, the assembly on the closures) or RK4 on ``constraintDynamics`` with a projection after
every step (:mod:`delta_pin.simulation.plant`). The fine steps the friction needs then cost
no Python call. When the kernel cannot be had, the simulator uses the Python plant, which
computes the same thing more slowly (tests hold the two to round-off), and says so once.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from ..exceptions import NonFiniteError, ParameterError
from ..kernel.handle import KernelModel
from ..kernel.handle import pointer as _ptr
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from .multirate import FRICTION_BAND, FRICTION_REFINE, FRICTION_RESOLUTION, FRICTION_STEPS
from .outcome import PeriodOutcome


class NativePlant:
    """The compiled twin of :class:`~delta_pin.simulation.plant.ClosedChainPlant`.

    ``advance`` runs the RK4 scheme and ``advance_multirate`` the multirate one; the
    outcomes' arrays are copies, so the plant's buffers can be reused.

    Raises:
        KernelUnavailable: when the kernel cannot be built or a joint type is unsupported.

    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None) -> None:
        self._kernel = KernelModel(model, friction)
        self.model, self.friction = model, self._kernel.friction
        self._lib, self._handle = self._kernel.lib, self._kernel.handle
        m = model.model
        self._nv = m.nv
        # Buffers the kernel reads and writes, with their pointers made once (a ctypes
        # pointer costs microseconds, as much as a fifth of a period's work).
        # q, v, a1 and info are views of one buffer, so that an outcome is one copy of it.
        nv = m.nv
        self._buffer = np.zeros(3 * nv + 6)
        self._q, self._v = self._buffer[:nv], self._buffer[nv:2 * nv]
        self._a1, self._info = self._buffer[2 * nv:3 * nv], self._buffer[3 * nv:]
        self._tau = np.zeros(3)
        self._params, self._params_key = np.zeros(7), None  # the multirate call's scalars
        self._ptrs = tuple(_ptr(a, ctypes.c_double) for a in (self._q, self._v, self._tau,
                                                                self._a1, self._info))
        self._params_ptr = _ptr(self._params, ctypes.c_double)
        # The multirate period reads and writes these buffers, bound once: its call then
        # passes one argument, not seven.
        pq, pv, ptau, pa1, pinfo = self._ptrs
        self._lib.dp_plant_bind(self._handle, pq, pv, ptau, self._params_ptr, pa1, pinfo)
        self._advance_bound = functools.partial(self._lib.dp_plant_advance_bound, self._handle)
        # The actuator lag of a period: (tau(t_k) - tau) per joint and its rate; a rate of 0
        # (the start, and every period without a lag) holds tau.
        self._lag = np.zeros(4)
        self._lib.dp_plant_bind_lag(self._handle, _ptr(self._lag, ctypes.c_double))
        self.refined_steps = 0
        self._ended: tuple[np.ndarray | None, np.ndarray | None] = (None, None)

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

    @property
    def engine_seconds(self) -> float:
        """The bare engine call's seconds, as the peers' plants name them.

        The kernel's own clock, which runs in the compiled loop's period calls as well.
        """
        return self.kernel_seconds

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
                substeps: int, refine: int = 1, band: float = FRICTION_BAND,
                lag: tuple | None = None) -> PeriodOutcome:
        """One control period, as :meth:`ClosedChainPlant.advance` (same scheme, in C++)."""
        self._load(q, v, tau, lag)
        pq, pv, ptau, pa1, pinfo = self._ptrs
        status = self._lib.dp_plant_advance(self._handle, pq, pv, ptau, period, substeps,
                                            refine, band, pa1, pinfo)
        return self._outcome(status)

    def advance_multirate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                          intervals: int = 1, steps: int = FRICTION_STEPS,
                          refine: int = FRICTION_REFINE, band: float = FRICTION_BAND,
                          resolution: float = FRICTION_RESOLUTION,
                          extrapolate: bool = False, lag: tuple | None = None) -> PeriodOutcome:
        """One control period by the multirate scheme (:mod:`.multirate`), in C++.

        ``extrapolate`` runs its multistep variant (one node an interval); ``lag`` is the
        actuator lag (:func:`delta_pin.simulation.chain.applied_torque`).
        """
        self._load(q, v, tau, lag)
        key = (period, intervals, steps, refine, band, resolution, float(bool(extrapolate)))
        if key != self._params_key:  # a run passes the same scalars every period
            for name, value in (("intervals", intervals), ("steps", steps), ("refine", refine)):
                if not (isinstance(value, int | np.integer) and value >= 1):
                    raise ParameterError(name, value, "an integer >= 1")
            self._params[:] = key
            self._params_key = key
        return self._outcome(self._advance_bound())  # the buffers bound in __init__

    def _load(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, lag: tuple | None = None
              ) -> None:
        # A period that starts where the last one ended (a closed loop's every period) finds
        # that state in the buffers already: the kernel leaves its end state there (and
        # leaves them alone on a failed period), and the last outcome's arrays, read-only,
        # cannot have been changed since.
        if q is not self._ended[0] or v is not self._ended[1]:
            self._q[:], self._v[:] = q, v
        self._tau[:] = tau
        if lag is not None:
            self._lag[:3], self._lag[3] = lag
        elif self._lag[3]:
            self._lag[3] = 0.0

    def _outcome(self, status: int) -> PeriodOutcome:
        if status != 0:
            raise NonFiniteError("plant state", f"theta={self._q[self.model.idx_act]}")
        nv = self._nv
        out = self._buffer.copy()  # the outcome's arrays are read-only views of this copy
        out.flags.writeable = False
        residual, rcond, refined = out[3 * nv:3 * nv + 3].tolist()  # one conversion, not three
        self.refined_steps += int(refined)
        q, v = out[:nv], out[nv:2 * nv]
        self._ended = (q, v)
        return PeriodOutcome(q, v, out[2 * nv:3 * nv], residual, rcond, out[3 * nv + 3:])


