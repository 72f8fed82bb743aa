"""The paper's PD controller, Eq. (19), on the joint error: its gains, law and kind."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..declarations import param
from ..exceptions import ParameterError
from .base import DISCRETISATIONS, Controller, DirtyDerivative, declares_native, gains_dict
from .registry import ControllerKind, register_kind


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

    kp: float | tuple[float, ...] = param(25.0, "N m/rad", (0.0, 1e4), "proportional gain k_p",
                                          "log", (2.0, 500.0))  # Section 6
    kd: float | tuple[float, ...] = param(1.0, "N m s/rad", (0.0, 1e3), "derivative gain k_d",
                                          "log", (0.05, 20.0))  # Section 6
    n: float = param(100.0, "rad/s", (1.0, 1e5), "derivative filter bandwidth N", "log",
                     (20.0, 2000.0))  # Section 6
    discretisation: str = param("backward_euler", "-", DISCRETISATIONS,
                                "how N s / (s + N) is sampled")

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


    def pd_gains(self) -> PDGains:
        """The PD gains alone (a kind's parameters that extend them keep more)."""
        return PDGains(**{f.name: getattr(self, f.name) for f in fields(PDGains)})




class PDLaw:
    """tau_PD = k_p r + k_d D(r), r = theta_d - theta, D the filtered derivative (Eq. (19))."""

    def __init__(self, gains: PDGains) -> None:
        self.gains = gains
        self._kp, self._kd = np.asarray(gains.kp), np.asarray(gains.kd)  # PDGains holds floats
        self._derivative: DirtyDerivative  # set by reset()

    def reset(self, sample_period: float) -> None:
        """Clear the derivative filter for a run sampled every ``sample_period`` [s]."""
        g = self.gains
        self._derivative = DirtyDerivative(g.n, sample_period, g.discretisation)

    def __call__(self, theta: np.ndarray, theta_d: np.ndarray) -> np.ndarray:
        r = theta_d - theta
        return self._kp * r + self._kd * self._derivative.update(r)  # Eq. (19)

    def native_parameters(self) -> dict[str, object]:
        """The PD's fields of its C form (kp, kd per joint, N, the discretisation)."""
        g = self.gains
        return {"kp": np.broadcast_to(g.kp, (3,)).tolist(),
                "kd": np.broadcast_to(g.kd, (3,)).tolist(), "n": g.n,
                "discretisation": g.discretisation}


class PDController(Controller):
    """PD only: the paper's baseline without disturbance compensation (Fig. 6)."""

    name = "pd_only"

    def __init__(self, gains: PDGains | None = None) -> None:
        super().__init__()
        self.pd = PDLaw((gains or PDGains()).pd_gains())

    def reset(self, sample_period: float) -> None:
        self.pd.reset(sample_period)

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        return self.pd(theta, theta_d)

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "pd": gains_dict(self.pd.gains)}

    def native_parameters(self) -> dict[str, object] | None:
        if not declares_native(self, PDController):
            return None
        return {"kind": "pd", **self.pd.native_parameters()}


register_kind(ControllerKind("pd", "PD alone (Eq. (19))", PDGains,
                             lambda context, gains: PDController(gains), ("kp", "kd", "n")))
