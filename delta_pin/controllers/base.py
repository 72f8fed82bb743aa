"""The controller interface, the PD gains of Eq. (19) and its filtered derivative.

A controller is constructed with whatever model knowledge it is allowed (the virtual
sensor only I; computed torque a whole ``DeltaModel``), and at each sample it is handed
only the time, the *measured* joint angles and the reference: that is all the simulator
passes in, so no controller can read the true state.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass

import numpy as np

from ..exceptions import ParameterError

DISCRETISATIONS = ("backward_euler", "forward_euler", "tustin")


@dataclass(frozen=True)
class PDGains:
    """PD(s) = k_p + k_d N s / (s + N) of Eq. (19), acting on the joint error.

    Attributes:
        kp: proportional gain [N m/rad] (torque units: docs/reading-the-paper.md, "PD units");
            one value for every joint or a tuple with one per joint.
        kd: derivative gain [N m s/rad], likewise.
        n: derivative filter bandwidth N [rad/s].
        discretisation: how N s / (s + N) is sampled: ``backward_euler`` (default; stable
            for any N T), ``forward_euler`` (Simulink's default, needs N T < 2) or ``tustin``.

    """

    kp: float | tuple[float, ...] = 25.0
    kd: float | tuple[float, ...] = 1.0
    n: float = 100.0
    discretisation: str = "backward_euler"

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "n"):
            value = getattr(self, name)
            if isinstance(value, list | tuple | np.ndarray):
                value = tuple(float(x) for x in value)
                object.__setattr__(self, name, value)
            if not all(math.isfinite(x) and x >= 0 for x in np.atleast_1d(value)):
                raise ParameterError(name, value, "non-negative finite gains")
        if isinstance(self.n, tuple):
            raise ParameterError("n", self.n, "one filter bandwidth for every joint")
        if self.discretisation not in DISCRETISATIONS:
            raise ParameterError("discretisation", self.discretisation,
                                 f"one of {DISCRETISATIONS}")

    @classmethod
    def for_poles(cls, inertia: np.ndarray, natural_frequency: float, damping: float,
                  n: float = 100.0) -> PDGains:
        """Per-joint gains for the poles of I s^2 + kd s + kp.

        kp = I w^2 and kd = 2 zeta I w for natural frequency w [rad/s] and damping ratio
        zeta (the paper's gains give w = 79 rad/s, zeta = 1.58 with I = 4.0258e-3 kg m^2).
        """
        diag = np.diag(inertia) if np.ndim(inertia) == 2 else np.atleast_1d(inertia)
        return cls(kp=tuple(diag * natural_frequency**2),
                   kd=tuple(2 * damping * diag * natural_frequency), n=n)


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


def gains_dict(obj: object) -> dict[str, object]:
    """A frozen dataclass as a JSON-ready dictionary."""
    return asdict(obj)  # type: ignore[call-overload]
