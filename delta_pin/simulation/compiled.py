"""The whole sampled loop in compiled code: the twin of the simulator's Python loop.

When a run's controller has a C form (``Controller.native_parameters()``: every built-in
kind but computed torque) or is computed torque on a model the kernel serves
(``Controller.native_computed_torque()``), and its plant is the compiled kernel's, the loop
runs in
``kernel/_compiled_loop.cpp``: sensor chain, controller, actuator chain, plant period,
guards and logging, sample after sample. Python prepares what the Python loop would (the
noise drawn beforehand from the same generator, the reference sampled, the initial state)
and raises, from what the loop left, the error the Python loop would have raised, with the
same message. The records equal the Python loop's (the tests hold them to 1e-9 rad and
N m; most controllers agree to the bit).

:func:`choose_loop` decides which loop a run takes (``SimulationSettings.loop``), and the
run's ``config["loop"]`` records it.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from ..console import Progress
from ..controllers.base import Controller
from ..exceptions import NonFiniteError, ParameterError, SimulationError, SingularConfigurationError
from ..kernel.compiled_loop import CTSpec, CTState, LoopArrays, LoopSpec, LoopState
from ..kernel.native_controller import CController, NativeParameters
from ..robot.kinematics import SINGULARITY_CONDITION_BOUND
from ..trajectories import JointReference
from .chain import Actuator, Sensor
from .native import NativePlant
from .result import SimulationResult
from .settings import SCHEME_TABLE, SimulationSettings

#: Samples per call of the compiled loop when no progress is shown: about a tenth of a
#: second, so that a signal is served promptly.
CHUNK_SAMPLES = 1000
_DP = ctypes.POINTER(ctypes.c_double)


def choose_loop(settings: SimulationSettings, controller: Controller, plant: object) -> str:
    """``native`` or ``python``: the loop a run takes.

    ``auto`` takes the compiled loop where the controller has a C form and the plant is the
    compiled kernel's; ``native`` insists on it.

    Raises:
        ParameterError: for ``loop = "native"`` where it cannot be had, saying why.

    """
    if settings.loop == "python":
        return "python"
    why = None
    if not isinstance(plant, NativePlant):
        why = f"the compiled kernel's plant (this run's is {type(plant).__name__})"
    elif controller.native_parameters() is None and controller.native_computed_torque() is None:
        why = (f"a controller with a C form (a built-in kind, computed torque on a Delta "
               f"model included); {controller.name!r} runs in Python")
    if why is None:
        return "native"
    if settings.loop == "native":
        raise ParameterError("loop", "native", why)
    return "python"


def _pointer(array: np.ndarray):
    return array.ctypes.data_as(_DP)


def _rows(array: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=float)


class CompiledLoop:
    """The run's loop in the kernel; the interface of the simulator's Python loop.

    ``k`` is the sample being run and ``logged`` the samples logged, when it stops.
    """

    def __init__(self, out: SimulationResult, controller: Controller, model: object,
                 settings: SimulationSettings, plant: NativePlant, integration: dict,
                 sensor: Sensor, actuator: Actuator) -> None:
        self.out, self.controller, self.model = out, controller, model
        self.settings, self.plant, self.sensor, self.actuator = settings, plant, sensor, actuator
        self.k = self.logged = 0
        fields = controller.native_parameters()
        self.c = None if fields is None else CController(
            plant._lib, NativeParameters.of(fields, settings.sample_period))
        self.ct = None if fields is not None else controller.native_computed_torque()
        self.spec = self._spec(integration)

    def _spec(self, plan: dict) -> LoopSpec:
        s, sensor, actuator = self.settings, self.sensor, self.actuator
        spec = LoopSpec()
        spec.samples = len(self.out.t)
        scheme = SCHEME_TABLE[plan["scheme"]]
        spec.multirate = int(scheme.method == "advance_multirate")
        spec.period = s.sample_period
        if spec.multirate:
            values = (s.sample_period, plan["substeps"], plan["friction_steps"],
                      plan["friction_refine"], plan["friction_band"],
                      plan["friction_resolution"], float(scheme.extrapolate))
        else:
            values = (plan["substeps"], plan["friction_refine"], plan["friction_band"],
                      0.0, 0.0, 0.0, 0.0)
        spec.scheme = (ctypes.c_double * 7)(*values)
        spec.quantum = sensor.quantum or 0.0
        spec.delay = sensor.delay
        spec.limited = int(actuator.limit is not None)
        if actuator.limit is not None:
            spec.limit = (ctypes.c_double * 3)(*actuator.limit.tolist())
        spec.lag_rate, spec.lag_decay = actuator.rate, actuator.decay
        spec.closure_bound, spec.max_angle = s.closure_bound, s.max_joint_angle
        spec.rcond_bound = 1.0 / SINGULARITY_CONDITION_BOUND
        geometry = getattr(self.model, "geometry", None)
        spec.check_every = s.check_every if geometry is not None else 0
        if geometry is not None:
            spec.lower_arm, spec.upper_arm = geometry.lower_arm_length, geometry.upper_arm_length
            spec.base_radius, spec.platform_radius = (geometry.base_radius,
                                                      geometry.platform_radius)
            spec.u = (ctypes.c_double * 9)(*np.ravel(geometry.rotations[:, :, 0]).tolist())
        spec.bound = SINGULARITY_CONDITION_BOUND
        return spec

    def run(self, state, t: np.ndarray, ref: JointReference, bar: Progress,
            progress: bool) -> None:
        """Run every sample (or raise, with ``k`` and ``logged`` telling where)."""
        out, plant = self.out, self.plant
        n = len(t)
        inputs = [_rows(a) for a in (t, ref.theta, ref.theta_dot, ref.theta_ddot,
                                     self.sensor.noise)]
        measured = self.sensor.measured if self.sensor.measured is not None else np.zeros(
            (n, 3))
        columns = (out.theta, out.theta_dot, out.theta_ddot, out.tau, out.tau_command,
                   out.zeta_hat, out.x1_hat, out.x2_hat, out.gain, out.platform,
                   out.closure_residual, measured)
        for column in columns:  # written in place by the loop
            if not (column.flags.c_contiguous and column.dtype == np.float64):
                raise ParameterError("result", "its arrays", "C-contiguous float64 columns")
        arrays = LoopArrays(*(_pointer(a) for a in (*inputs, *columns)))
        loop_state = LoopState()
        loop_state.residual = float(state.closure_residual)
        loop_state.platform = (ctypes.c_double * 3)(*np.asarray(state.platform_position,
                                                                dtype=float).tolist())
        q, v = _rows(state.q).copy(), _rows(state.v).copy()
        lib, handle = plant._lib, plant._handle
        ct_spec, ct_state, warm = self._computed_torque()
        args = (handle, ctypes.byref(self.spec), ctypes.byref(arrays), ctypes.byref(loop_state),
                None if self.c is None else self.c.pointer,
                None if ct_spec is None else ctypes.byref(ct_spec),
                None if ct_state is None else ctypes.byref(ct_state),
                _pointer(q), _pointer(v), _pointer(plant._lag))
        chunk = max(n // 200, 1) if progress else CHUNK_SAMPLES
        times = t.tolist()
        assembled_at = None
        try:
            while loop_state.k < n:
                status = lib.dp_loop_run(*args, min(loop_state.k + chunk, n))
                self.logged = loop_state.logged
                if status == 0:
                    if progress:
                        bar.update(loop_state.k)
                    continue
                if status == 7:  # computed torque's model: an assembly, as ReducedTerms's
                    theta = np.array(loop_state.failed)
                    if assembled_at == loop_state.k:  # assembled afresh, and still failed
                        self.k = loop_state.k
                        raise NonFiniteError("reduced dynamics",
                                             f"no closed assembly at theta={theta}")
                    warm[:] = self.ct["assemble"](theta)
                    ct_state.warm, assembled_at = 1, loop_state.k
                    continue
                self._stop(status, loop_state, q, times)
        finally:
            plant.refined_steps += int(loop_state.refined)
            self.actuator.saturated = loop_state.saturated
            self.actuator.applied = np.array(loop_state.applied)

    def _computed_torque(self):
        """Computed torque's spec, state and warm-start buffer (Nones for a C controller)."""
        if self.ct is None:
            return None, None, None
        ct = self.ct
        spec = CTSpec()
        spec.model = ct["model"]
        spec.kp, spec.kd = (ctypes.c_double * 3)(*ct["kp"]), (ctypes.c_double * 3)(*ct["kd"])
        spec.fa, spec.fb = ct["fa"], ct["fb"]
        spec.friction = int(ct["friction"] is not None)
        if ct["friction"] is not None:
            for k, row in enumerate(ct["friction"]):
                spec.g[k] = (ctypes.c_double * 3)(*row)
        spec.stribeck = int(ct["stribeck"])
        self._warm = np.zeros(ct["nv"])
        state = CTState()
        state.q = _pointer(self._warm)
        return spec, state, self._warm

    def _stop(self, status: int, state: LoopState, q: np.ndarray, times: list) -> None:
        """Raise what the Python loop raises at this stop; return if the run goes on."""
        failed = np.array(state.failed)
        if status in (1, 2):  # in the sample itself: nothing of it is logged
            self.k = state.k
            tk = times[self.k]
            if status == 1:
                raise SimulationError(tk, f"controller {self.controller.name!r} returned "
                                          f"torque {failed!r}; expected 3 finite values")
            raise NonFiniteError("plant state", f"theta={q[self.model.idx_act]}")
        self.k = state.k - 1  # a guard after the sample's period
        t_end = times[self.k] + self.settings.sample_period
        theta_next = q[self.model.idx_act]
        if status == 3:
            raise SimulationError(t_end, f"closure residual {state.failed_value:.3g} m "
                                         f"exceeds {self.settings.closure_bound:.3g} m")
        if status == 4:
            raise SimulationError(t_end, f"theta = {theta_next} rad left the workspace "
                                         f"|theta_i| <= {self.settings.max_joint_angle} rad")
        if status == 5:
            rcond = state.failed_value
            raise SingularConfigurationError(theta_next, 1.0 / rcond if rcond else math.inf,
                                             SINGULARITY_CONDITION_BOUND,
                                             "parallel (passive closure block)")
        if status == 6:  # the fast test failed: the singular values decide
            self.model.geometry.check_conditioning(theta_next, np.array(state.platform))
            return  # conditioned after all: the loop goes on
        raise SimulationError(t_end, f"the compiled loop stopped with status {status}")
