"""The paper's virtual sensor: a super-twisting observer of Eqs. (5)-(6) and ζ̂ of Eq. (16).

It knows only the diagonal inertia I and the measured angles. Two forms of the second
injection are offered (docs/reading-the-paper.md, errata "Eq. (6), z2"):

``standard``
    z2 = lambda2 sign(x1_tilde): Davila, Fridman and Levant (IEEE TAC 2005), and the form
    for which the Lyapunov function of Eq. (10) (Moreno and Osorio, IEEE TAC 2012) holds.
``as_printed``
    z2 = lambda2 |x1_tilde|^(1/2) sign(x1_tilde), as Eq. (6) is printed.

The estimate is zeta_hat = I z2 (Eq. (16) with its missing dot restored). The observer is
sampled by explicit Euler at the control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..declarations import param
from ..exceptions import ParameterError
from .base import Estimator

Z2_FORMS = ("standard", "as_printed")


@dataclass(frozen=True)
class ObserverGains:
    """Gains and start of the super-twisting observer (Section 6 values).

    Attributes:
        lambda1: lambda_1i [rad^(1/2)/s].
        lambda2: lambda_2i [rad/s^2 for ``standard``; rad^(1/2)/s^2 for ``as_printed``].
        rho: the assumed bound of Eq. (8) on |zeta / I| [rad/s^2].
        z2_form: ``standard`` or ``as_printed`` (see the module docstring).
        x1_hat0: initial position estimate [rad] (0.5: docs/reading-the-paper.md).
        x2_hat0: initial rate estimate [rad/s].

    """

    lambda1: float = param(50.0, "rad^(1/2)/s", (1e-6, 1e6), "observer gain lambda_1", "log",
                           (5.0, 500.0))  # Section 6
    lambda2: float = param(5000.0, "rad/s^2", (1e-6, 1e9), "observer gain lambda_2 "
                           "(rad^(1/2)/s^2 as printed)", "log", (100.0, 1e5))  # Section 6
    rho: float = param(100.0, "rad/s^2", (1e-6, 1e9), "the assumed bound of Eq. (8)", "log")
    z2_form: str = param("as_printed", "-", Z2_FORMS, "z2 of Eq. (6): as printed or standard")
    x1_hat0: float = param(0.5, "rad", (-3.2, 3.2), "initial position estimate")
    x2_hat0: float = param(0.0, "rad/s", (-1e3, 1e3), "initial rate estimate")

    def __post_init__(self) -> None:
        for name in ("lambda1", "lambda2", "rho"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a positive finite gain")
        if self.z2_form not in Z2_FORMS:
            raise ParameterError("z2_form", self.z2_form, f"one of {Z2_FORMS}")

    def paper_condition_holds(self, rho: float | None = None) -> bool:
        """Eq. (15): lambda1 > 0 and lambda2 > (rho lambda1^2 + 2 rho^2) / lambda1^2.

        lambda1 > 0 holds for every ``ObserverGains`` (it refuses others), so only the
        second inequality is tested.
        """
        rho = self.rho if rho is None else rho
        return self.lambda2 > (rho * self.lambda1**2 + 2 * rho**2) / self.lambda1**2


def _floats(value) -> list[float]:
    return [float(x) for x in np.ravel(value)]


class _FloatState:
    """A state kept in the instance's ``attr`` as Python floats, one per joint, as an array."""

    def __init__(self, attr: str, doc: str) -> None:
        self.attr, self.__doc__ = attr, doc

    def __get__(self, obj: object, owner: type | None = None):
        if obj is None:  # on the class: the descriptor, for its documentation
            return self
        return np.array(getattr(obj, self.attr))

    def __set__(self, obj: object, value) -> None:
        setattr(obj, self.attr, _floats(value))


class SuperTwistingObserver(Estimator):
    """Eqs. (5)-(6) for three decoupled joints, explicit Euler at the sample period.

    Args:
        known_inertia: I, (n, n) diagonal or n values [kg m^2] (the only model knowledge);
            a scalar means three equal joints.
        gains: the observer's gains.

    """

    name = "super_twisting"

    def __init__(self, known_inertia: np.ndarray, gains: ObserverGains | None = None) -> None:
        super().__init__(known_inertia)
        self.gains = gains or ObserverGains()
        self._inertia = self.inertia.tolist()
        self._set_start()

    # The observer runs once a sample on three joints, where a numpy operation costs ten
    # times the arithmetic it does, so its state is kept as Python floats, one per joint
    # (docs/history/speed.md), and shown as arrays.
    x1_hat = _FloatState("_x1", "The position estimate x1_hat (n,) [rad].")
    x2_hat = _FloatState("_x2", "The rate estimate x2_hat (n,) [rad/s].")
    z1 = _FloatState("_z1", "The first injection z1 of the last estimate (n,) [rad/s].")
    z2 = _FloatState("_z2", "The second injection z2 of the last estimate (n,) [rad/s^2].")

    def native_parameters(self) -> dict[str, object] | None:
        if type(self) is not SuperTwistingObserver:
            return None
        g = self.gains
        return {"kind": "virtual_sensor", "lambda1": g.lambda1, "lambda2": g.lambda2,
                "z2_standard": int(g.z2_form == "standard"), "x1_hat0": g.x1_hat0,
                "x2_hat0": g.x2_hat0}

    def reset(self, sample_period: float) -> None:
        """Back to the initial estimates, for a run sampled every ``sample_period`` [s]."""
        self.start(sample_period)
        self._set_start()

    def _set_start(self) -> None:
        g = self.gains
        n = len(self._inertia)
        self._x1 = [float(g.x1_hat0)] * n
        self._x2 = [float(g.x2_hat0)] * n
        self._z1 = [0.0] * n
        self._z2 = [0.0] * n

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        """Injections from the measured ``theta``; return zeta_hat = I z2 [N m] (Eq. (16))."""
        g = self.gains
        lambda1, lambda2, standard = g.lambda1, g.lambda2, g.z2_form == "standard"
        z1, z2, zeta = [], [], []
        for th, x1, inertia in zip(theta.tolist(), self._x1, self._inertia, strict=True):
            err = th - x1  # x1_tilde = x1 - x1_hat
            root = math.copysign(math.sqrt(abs(err)), err)  # 0 at 0, NaN at NaN
            z1.append(lambda1 * root)  # Eq. (6), z1
            if standard:  # Eq. (6) corrected (docs/reading-the-paper.md)
                z2.append(lambda2 * (1.0 if err > 0 else -1.0 if err < 0 else err))
            else:
                z2.append(lambda2 * root)  # Eq. (6) as printed
            # Eq. (16) with the dot restored (docs/reading-the-paper.md)
            zeta.append(inertia * z2[-1])
        self._z1, self._z2 = z1, z2
        return np.array(zeta)

    def propagate(self, tau: np.ndarray) -> None:
        """Advance Eq. (5) one sample with the applied torque ``tau`` [N m]."""
        sample_period = self.sample_period
        x1_next, x2_next = [], []
        for t, x1, x2, inertia, z1, z2 in zip(tau.tolist(), self._x1, self._x2, self._inertia,
                                               self._z1, self._z2, strict=True):
            x1_next.append(x1 + sample_period * (x2 + z1))  # Eq. (5)
            x2_next.append(x2 + sample_period * (t / inertia + z2))  # Eq. (5)
        self._x1, self._x2 = x1_next, x2_next
