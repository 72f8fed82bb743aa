"""The controller interface and the filtered derivative of Eq. (19).

A controller is constructed with whatever model knowledge it is allowed (the virtual
sensor only I; computed torque a whole ``DeltaModel``), and at each sample it is handed
only the time, the *measured* joint angles and the reference: that is all the simulator
passes in, so no controller can read the true state.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict

import numpy as np

from ..exceptions import ParameterError

DISCRETISATIONS = ("backward_euler", "forward_euler", "tustin")


class DirtyDerivative:
    """Sampled N s / (s + N): the filtered derivative of a vector signal.

    Args:
        n: bandwidth N [rad/s].
        sample_period: T [s].
        discretisation: one of ``DISCRETISATIONS``.

    """

    def __init__(self, n: float, sample_period: float, discretisation: str) -> None:
        nt = n * sample_period
        if discretisation == "backward_euler":  # s = (1 - 1/z) / T
            self._a, self._b = 1.0 / (1.0 + nt), n / (1.0 + nt)
        elif discretisation == "forward_euler":  # s = (z - 1) / T
            self._a, self._b = 1.0 - nt, n
        elif discretisation == "tustin":  # s = 2 (z - 1) / (T (z + 1))
            two_t = 2.0 / sample_period
            self._a, self._b = (two_t - n) / (two_t + n), 2.0 * n / sample_period / (two_t + n)
        else:
            raise ParameterError("discretisation", discretisation, f"one of {DISCRETISATIONS}")
        if abs(self._a) >= 1.0:
            raise ParameterError("n", n, f"N T < 2 for {discretisation} (got N T = {nt:.3g})")
        self._last: np.ndarray | None = None
        self.value: np.ndarray | None = None

    def update(self, x: np.ndarray) -> np.ndarray:
        """Feed the next sample; return the derivative estimate [unit of x / s]."""
        if self._last is None:  # no derivative kick on the first sample
            self._last = x.copy()
            self.value = 0.0  # the recursion's start: it returns zeros shaped like x
        self.value = self._a * self.value + self._b * (x - self._last)
        self._last = x.copy()
        return self.value


class Controller(ABC):
    """A sampled joint-space controller.

    Subclasses set ``name`` and fill ``telemetry`` (``zeta_hat``, ``x1_hat``, ``x2_hat``,
    ``gain``: the values at the current sample) where they have them.
    """

    name: str = "controller"

    def __init__(self) -> None:
        self.telemetry: dict[str, np.ndarray] = {}

    @abstractmethod
    def reset(self, sample_period: float) -> None:
        """Start a new run sampled every ``sample_period`` [s]."""

    @abstractmethod
    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        """Torque [N m] from the measured angles ``theta`` and the reference at ``t``."""

    def describe(self) -> dict[str, object]:
        """The controller's configuration, for records."""
        return {"name": self.name}

    def native_parameters(self) -> dict[str, object] | None:
        """The fields of its C form (``dp_params`` of ``kernel/c/dp_controllers.h``), or None.

        A controller with a C form runs in the compiled loop (``SimulationSettings.loop``)
        and can be exported (``delta-pin export``); the tests hold the two equal. None (the
        default, and every user's controller) runs in the Python loop. A class has a C form
        only where its own body says so (:func:`declares_native`): a subclass that changes
        a method runs its own Python.
        """
        return None

    def native_computed_torque(self) -> dict[str, object] | None:
        """Computed torque's form in the kernel (its model's plant, gains, filter), or None.

        Only :class:`~delta_pin.controllers.ComputedTorqueController` has one, after
        :meth:`reset`, when its model's terms come from the kernel: it then runs in the
        compiled loop too.
        """
        return None


def declares_native(obj: object, cls: type) -> bool:
    """Whether ``obj`` is exactly of class ``cls``, whose C form is therefore its own."""
    return type(obj) is cls


def gains_dict(obj: object) -> dict[str, object]:
    """A frozen dataclass as a JSON-ready dictionary."""
    return asdict(obj)  # type: ignore[call-overload]
