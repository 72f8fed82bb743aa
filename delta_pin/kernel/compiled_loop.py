"""The compiled loop's structures (``_compiled_loop.cpp``) as ctypes mirrors.

:class:`LoopSpec` (sizes, the scheme, the chain, the guards), :class:`LoopArrays` (the
reference and noise it reads, the record's columns it writes) and :class:`LoopState` (where
it is, and what a stop left) have the layouts of the C++ structs of the same names; the
kernel reports their sizes and :func:`declare` refuses a library whose sizes differ. The
statuses of ``dp_loop_run`` are :data:`LOOP_STATUS`.
"""

from __future__ import annotations

import ctypes

from ..exceptions import KernelUnavailable

_D = ctypes.c_double
_DP = ctypes.POINTER(ctypes.c_double)

#: dp_loop_run's statuses: what stopped a chunk of samples.
LOOP_STATUS = {0: "done", 1: "torque", 2: "plant", 3: "closure", 4: "workspace", 5: "rcond",
               6: "condition", 7: "assemble"}


class LoopSpec(ctypes.Structure):
    """A run's sizes, scheme, sensor and actuator chain and guards."""

    _fields_ = [("samples", ctypes.c_int), ("multirate", ctypes.c_int), ("period", _D),
                ("scheme", _D * 7), ("quantum", _D), ("delay", ctypes.c_int),
                ("limited", ctypes.c_int), ("limit", _D * 3), ("lag_rate", _D),
                ("lag_decay", _D), ("closure_bound", _D), ("max_angle", _D),
                ("rcond_bound", _D), ("check_every", ctypes.c_int), ("lower_arm", _D),
                ("upper_arm", _D), ("base_radius", _D), ("platform_radius", _D),
                ("u", _D * 9), ("bound", _D)]


class LoopArrays(ctypes.Structure):
    """Pointers to the arrays a run reads and writes (samples x 3, row-major; t alone)."""

    _fields_ = [(name, _DP) for name in (
        "t", "theta_ref", "theta_dot_ref", "theta_ddot_ref", "noise", "theta", "theta_dot",
        "theta_ddot", "tau", "tau_command", "zeta_hat", "x1_hat", "x2_hat", "gain", "platform",
        "closure_residual", "measured")]


class LoopState(ctypes.Structure):
    """Where a run is between chunks, and the values a stop left."""

    _fields_ = [("k", ctypes.c_int), ("logged", ctypes.c_int), ("saturated", ctypes.c_int),
                ("applied", _D * 3), ("residual", _D), ("platform", _D * 3),
                ("failed", _D * 3), ("failed_value", _D), ("refined", _D)]


class CTSpec(ctypes.Structure):
    """Computed torque through the kernel: its model's plant, gains, rate filter, friction."""

    _fields_ = [("model", ctypes.c_void_p), ("kp", _D * 3), ("kd", _D * 3), ("fa", _D),
                ("fb", _D), ("friction", ctypes.c_int), ("g", (_D * 3) * 6),
                ("stribeck", ctypes.c_int)]


class CTState(ctypes.Structure):
    """Computed torque's state: started, a warm start present, its rate filter, the start."""

    _fields_ = [("started", ctypes.c_int), ("warm", ctypes.c_int), ("last", _D * 3),
                ("rate", _D * 3), ("q", _DP)]


def declare(lib: ctypes.CDLL) -> None:
    """The loop's signatures; refuse a library whose structures are not these.

    Raises:
        KernelUnavailable: when a structure's size in the library differs from its mirror's.

    """
    vp = ctypes.c_void_p
    for name, mirror in (("spec", LoopSpec), ("arrays", LoopArrays), ("state", LoopState),
                         ("ct_spec", CTSpec), ("ct_state", CTState)):
        function = getattr(lib, f"dp_loop_sizeof_{name}")
        function.restype = ctypes.c_int
        if function() != ctypes.sizeof(mirror):
            raise KernelUnavailable(f"the kernel's {name} structure is {function()} bytes, "
                                    f"its Python mirror {ctypes.sizeof(mirror)}: a stale build")
    lib.dp_loop_run.argtypes = [vp, ctypes.POINTER(LoopSpec), ctypes.POINTER(LoopArrays),
                                ctypes.POINTER(LoopState), vp, ctypes.POINTER(CTSpec),
                                ctypes.POINTER(CTState), _DP, _DP, _DP, ctypes.c_int]
    lib.dp_loop_run.restype = ctypes.c_int
