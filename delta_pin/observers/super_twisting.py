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

from ..exceptions import ParameterError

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

    lambda1: float = 50.0
    lambda2: float = 5000.0
    rho: float = 100.0
    z2_form: str = "as_printed"
    x1_hat0: float = 0.5
    x2_hat0: float = 0.0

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


def diagonal_inertia(known_inertia) -> np.ndarray:
    """The known I as one value per joint [kg m^2].

    From an (n, n) diagonal matrix, n values, or a scalar for three equal joints.

    Raises:
        ParameterError: for a matrix that is not diagonal, or a value that is not positive.

    """
    inertia = np.asarray(known_inertia, dtype=float)
    if inertia.ndim == 2:
        if inertia.shape[0] != inertia.shape[1] or np.any(inertia != np.diag(np.diag(inertia))):
            raise ParameterError("known_inertia", inertia.tolist(), "a diagonal matrix")
        inertia = np.diag(inertia)
    elif inertia.ndim == 0:
        inertia = np.full(3, float(inertia))
    if inertia.ndim != 1 or not np.all(np.isfinite(inertia) & (inertia > 0)):
        raise ParameterError("known_inertia", inertia.tolist(),
                             "positive inertias: a scalar, one per joint, or a diagonal matrix")
    return inertia.copy()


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


class SuperTwistingObserver:
    """Eqs. (5)-(6) for three decoupled joints, explicit Euler at the sample period.

    Args:
        known_inertia: I, (n, n) diagonal or n values [kg m^2] (the only model knowledge);
            a scalar means three equal joints.
        gains: the observer's gains.

    """

    def __init__(self, known_inertia: np.ndarray, gains: ObserverGains | None = None) -> None:
        self.inertia = diagonal_inertia(known_inertia)
        self.gains = gains or ObserverGains()
        self._inertia = self.inertia.tolist()
        self.reset()

    # The observer runs once a sample on three joints, where a numpy operation costs ten
    # times the arithmetic it does, so its state is kept as Python floats, one per joint
    # (README, "Speed"), and shown as arrays.
    x1_hat = _FloatState("_x1", "The position estimate x1_hat (n,) [rad].")
    x2_hat = _FloatState("_x2", "The rate estimate x2_hat (n,) [rad/s].")
    z1 = _FloatState("_z1", "The first injection z1 of the last estimate (n,) [rad/s].")
    z2 = _FloatState("_z2", "The second injection z2 of the last estimate (n,) [rad/s^2].")

    def reset(self) -> None:
        """Back to the initial estimates."""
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

    def propagate(self, tau: np.ndarray, sample_period: float) -> None:
        """Advance Eq. (5) one sample with the applied torque ``tau`` [N m]."""
        x1_next, x2_next = [], []
        for t, x1, x2, inertia, z1, z2 in zip(tau.tolist(), self._x1, self._x2, self._inertia,
                                               self._z1, self._z2, strict=True):
            x1_next.append(x1 + sample_period * (x2 + z1))  # Eq. (5)
            x2_next.append(x2 + sample_period * (t / inertia + z2))  # Eq. (5)
        self._x1, self._x2 = x1_next, x2_next
