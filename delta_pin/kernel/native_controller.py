"""The C controllers (``kernel/c/dp_controllers.c``) from Python: their parameters and a step.

:class:`NativeParameters` mirrors ``dp_params`` field for field; :class:`CController` owns
one ``dp_controller`` in the kernel's library and steps it, for the compiled loop and for
the tests that hold the C code equal to the Python controllers. A built-in controller
gives its parameters through ``Controller.native_parameters()``
(:mod:`delta_pin.controllers.base`).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping

import numpy as np

from ..exceptions import KernelUnavailable, ParameterError

#: The C kinds, by the names of the controller kinds they implement (enum dp_kind).
NATIVE_KINDS = {"pd": 0, "virtual_sensor": 1, "sto_filtered": 2, "levant_third_order": 3,
                "linear_eso": 4, "time_delay": 5}
#: The PD's discretisations (enum dp_discretisation).
NATIVE_DISCRETISATIONS = {"backward_euler": 0, "forward_euler": 1, "tustin": 2}
#: What dp_controller_init's negative statuses mean.
INIT_ERRORS = {-1: "an unknown kind", -2: "an unknown discretisation",
               -3: "a derivative filter with |pole| >= 1 (N T too large for it)",
               -4: "a period or an inertia that is not positive"}

_D3 = ctypes.c_double * 3


class NativeParameters(ctypes.Structure):
    """``dp_params`` of dp_controllers.h: a controller's parameters in physical units."""

    _fields_ = [("kind", ctypes.c_int), ("period", ctypes.c_double), ("kp", _D3), ("kd", _D3),
                ("n", ctypes.c_double), ("discretisation", ctypes.c_int),
                ("sign", ctypes.c_double), ("adaptive", ctypes.c_int),
                ("kt", ctypes.c_double), ("e_max", ctypes.c_double), ("inertia", _D3),
                ("lambda1", ctypes.c_double), ("lambda2", ctypes.c_double),
                ("z2_standard", ctypes.c_int), ("x1_hat0", ctypes.c_double),
                ("x2_hat0", ctypes.c_double), ("bandwidth", ctypes.c_double),
                ("rho", ctypes.c_double)]

    @classmethod
    def of(cls, fields: Mapping[str, object], period: float) -> NativeParameters:
        """The structure of ``fields`` (a controller's ``native_parameters()``) at ``period``.

        Raises:
            ParameterError: naming a field that is not one of ``dp_params``'.

        """
        known = {name for name, _ in cls._fields_}
        out = cls()
        out.period = float(period)
        out.kt, out.e_max, out.sign = 0.5, 1.0, -1.0  # unused by PD; valid for init
        for name, value in fields.items():
            if name not in known:
                raise ParameterError("native parameter", name, f"one of {sorted(known)}")
            if name in ("kp", "kd", "inertia"):
                setattr(out, name, _D3(*np.broadcast_to(np.asarray(value, float), (3,))))
            elif name == "kind":
                out.kind = NATIVE_KINDS[value] if isinstance(value, str) else int(value)
            elif name == "discretisation":
                out.discretisation = NATIVE_DISCRETISATIONS[value]
            else:
                setattr(out, name, value)
        return out

    def as_dict(self) -> dict[str, object]:
        """The fields as plain values (arrays as lists)."""
        out: dict[str, object] = {}
        for name, _ in self._fields_:
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, ctypes.Array) else value
        return out


class NativeTelemetry(ctypes.Structure):
    """``dp_telemetry``: what a step logs beside the torque."""

    _fields_ = [("zeta_hat", _D3), ("gain", _D3), ("x1_hat", _D3), ("x2_hat", _D3),
                ("has_zeta", ctypes.c_int), ("has_gain", ctypes.c_int),
                ("has_x1", ctypes.c_int), ("has_x2", ctypes.c_int)]

    def as_dict(self) -> dict[str, np.ndarray]:
        """The telemetry a Python controller would set: only what this one has."""
        out = {}
        for key, flag in (("zeta_hat", "has_zeta"), ("gain", "has_gain"), ("x1_hat", "has_x1"),
                          ("x2_hat", "has_x2")):
            if getattr(self, flag):
                out[key] = np.array(getattr(self, key))
        return out


def declare(lib: ctypes.CDLL) -> None:
    """The C controllers' signatures in the kernel's library."""
    vp, dp = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)
    lib.dp_controller_size.restype = ctypes.c_int
    lib.dp_controller_init.argtypes = [vp, ctypes.POINTER(NativeParameters)]
    lib.dp_controller_init.restype = ctypes.c_int
    lib.dp_controller_reset.argtypes = [vp]
    lib.dp_controller_step.argtypes = [vp, ctypes.c_double, dp, dp, dp, dp, dp]
    lib.dp_controller_step.restype = ctypes.c_int
    lib.dp_controller_telemetry.argtypes = [vp]
    lib.dp_controller_telemetry.restype = ctypes.POINTER(NativeTelemetry)


class CController:
    """One C controller (a ``dp_controller`` in memory owned here), stepped from Python.

    Args:
        lib: the loaded kernel (:func:`delta_pin.kernel.load_kernel`).
        params: its parameters.

    Raises:
        KernelUnavailable: without a kernel.
        ParameterError: for parameters ``dp_controller_init`` refuses (the reason named).

    """

    def __init__(self, lib: ctypes.CDLL | None, params: NativeParameters) -> None:
        if lib is None:
            raise KernelUnavailable("the C controllers run in the compiled kernel, which is "
                                    "unavailable")
        self.lib, self.params = lib, params
        self._memory = ctypes.create_string_buffer(lib.dp_controller_size())
        self.pointer = ctypes.cast(self._memory, ctypes.c_void_p)
        status = lib.dp_controller_init(self.pointer, ctypes.byref(params))
        if status != 0:
            raise ParameterError("controller", params.as_dict(),
                                 f"parameters the C controller takes (it found "
                                 f"{INIT_ERRORS.get(status, status)})")
        self._tau = np.zeros(3)
        self._in = [np.zeros(3) for _ in range(4)]
        self._ptrs = [a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for a in self._in]
        self._tau_ptr = self._tau.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def reset(self) -> None:
        """Back to the initial state (a new run at the same period)."""
        self.lib.dp_controller_reset(self.pointer)

    def step(self, t: float, theta, theta_d, theta_dot_d, theta_ddot_d) -> np.ndarray:
        """The torque of one sample [N m] (a copy)."""
        for buffer, value in zip(self._in, (theta, theta_d, theta_dot_d, theta_ddot_d),
                                 strict=True):
            buffer[:] = value
        self.lib.dp_controller_step(self.pointer, float(t), *self._ptrs, self._tau_ptr)
        return self._tau.copy()

    @property
    def telemetry(self) -> dict[str, np.ndarray]:
        """The last step's telemetry, as the Python controller's."""
        return self.lib.dp_controller_telemetry(self.pointer).contents.as_dict()


def finite_parameters(fields: Mapping[str, object]) -> bool:
    """Whether every number among ``fields`` is finite (a C step needs no more checks)."""
    for value in fields.values():
        for x in np.ravel(np.asarray(value, dtype=object)):
            if isinstance(x, float) and not math.isfinite(x):
                return False
    return True
