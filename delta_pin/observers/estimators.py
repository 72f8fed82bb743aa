"""The disturbance estimators a practitioner would pick instead of the paper's.

Each knows only the diagonal inertia I and the measured angles, estimates zeta in
I theta_ddot = tau + zeta, and follows one interface: :meth:`estimate` (from the angle
measured at this sample, before the torque is known) then :meth:`propagate` (with the
torque applied). Each has one tuning rule, in terms of a bandwidth ``w_o`` [rad/s] and a
design bound ``rho`` on |zeta / I| [rad/s^2], applied identically in every scenario
(:class:`EstimatorTuning`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError
from .super_twisting import ObserverGains, SuperTwistingObserver


@dataclass(frozen=True)
class EstimatorTuning:
    """The one tuning rule of every estimator.

    Attributes:
        bandwidth: w_o, the estimators' bandwidth [rad/s]. Default 3 times the PD's
            nominal natural frequency (sqrt(25 / 4.0258e-3) = 78.8 rad/s): 236 rad/s.
        rho: the design bound on |zeta / I| a user would take from the actuators' peak
            torque over I [rad/s^2]; the Levant gains follow from it.

    """

    bandwidth: float = 3.0 * math.sqrt(25.0 / 4.02576e-3)
    rho: float = 5000.0

    def __post_init__(self) -> None:
        for name in ("bandwidth", "rho"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a positive finite number")


def _diag(known_inertia: np.ndarray) -> np.ndarray:
    inertia = np.asarray(known_inertia, dtype=float)
    return (np.diag(inertia) if inertia.ndim == 2
            else np.broadcast_to(inertia, (3,)).copy() if inertia.ndim == 0 else inertia)


class FilteredSuperTwisting(SuperTwistingObserver):
    """Standard super-twisting observer, zeta_hat = I LPF(z2): the equivalent injection.

    The switching injection z2 = l2 sign(x1~) averages to zeta / I on the sliding surface;
    a first-order low-pass filter at w_o recovers it (Davila, Fridman and Levant, IEEE TAC
    50(11), 2005, Sec. IV). Gains: Levant's l1 = 1.5 sqrt(rho), l2 = 1.1 rho (Int. J.
    Control 76(9/10), 2003).
    """

    name = "sto_filtered"

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        self.tuning = tuning or EstimatorTuning()
        rho = self.tuning.rho
        gains = ObserverGains(lambda1=1.5 * math.sqrt(rho), lambda2=1.1 * rho, rho=rho,
                              z2_form="standard", x1_hat0=0.0)
        super().__init__(known_inertia, gains)

    def reset(self) -> None:
        super().reset()
        self.filtered = np.zeros(len(self.inertia))
        self._alpha = None

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        super().estimate(theta)
        return self.inertia * self.filtered

    def propagate(self, tau: np.ndarray, sample_period: float) -> None:
        if self._alpha is None:  # exact discretisation of 1 / (s / w_o + 1)
            self._alpha = 1.0 - math.exp(-self.tuning.bandwidth * sample_period)
        self.filtered = self.filtered + self._alpha * (self.z2 - self.filtered)
        super().propagate(tau, sample_period)


class LevantDifferentiatorObserver:
    """Third-order sliding-mode observer: Levant's robust exact differentiator form.

    With e = x1_hat - theta:
        x1_hat' = x2_hat - 3 L^(1/3) |e|^(2/3) sign(e)
        x2_hat' = tau / I + x3_hat - 1.5 L^(2/3) |e|^(1/3) sign(e)
        x3_hat' = -1.1 L sign(e)
    and zeta_hat = I x3_hat, a continuous state (Levant, Int. J. Control 76(9/10), 2003,
    coefficients 3, 1.5, 1.1). L bounds |d(zeta / I)/dt|. Friction switching makes the true
    bound enormous, and x3_hat then chatters by 1.1 L T a sample; the rule L = rho w_o / 100
    (zeta / I sweeping its design bound in 100 / w_o = 0.42 s) was set once, on the nominal
    noiseless scenario (README), and is applied unchanged everywhere. Explicit Euler at
    the sample period.
    """

    name = "levant_third_order"

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        self.inertia = _diag(known_inertia)
        self.tuning = tuning or EstimatorTuning()
        self.lipschitz = self.tuning.rho * self.tuning.bandwidth / 100.0
        self.reset()

    def reset(self) -> None:
        n = len(self.inertia)
        self.x1_hat = None
        self.x2_hat = np.zeros(n)
        self.x3_hat = np.zeros(n)
        self._e = np.zeros(n)

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        if self.x1_hat is None:
            self.x1_hat = theta.copy()
        self._e = self.x1_hat - theta
        return self.inertia * self.x3_hat

    def propagate(self, tau: np.ndarray, sample_period: float) -> None:
        el, e = self.lipschitz, self._e
        s = np.sign(e)
        a = np.abs(e)
        x2, x3 = self.x2_hat, self.x3_hat
        self.x1_hat = self.x1_hat + sample_period * (x2 - 3.0 * el ** (1 / 3) * a ** (2 / 3) * s)
        self.x2_hat = x2 + sample_period * (tau / self.inertia + x3
                                            - 1.5 * el ** (2 / 3) * a ** (1 / 3) * s)
        self.x3_hat = x3 - sample_period * 1.1 * el * s


class LinearESO:
    """Linear extended-state observer (ADRC), bandwidth-parameterised.

    Per joint with b0 = 1 / I and e = theta - z1:
        z1' = z2 + 3 w_o e,  z2' = z3 + b0 tau + 3 w_o^2 e,  z3' = w_o^3 e,
    zeta_hat = I z3 (Gao, "Scaling and bandwidth-parameterization based controller
    tuning", ACC 2003; Han, IEEE TIE 56(3), 2009). Discretised exactly for the sampled
    measurement by a zero-order hold of tau and e over the period.
    """

    name = "linear_eso"

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        self.inertia = _diag(known_inertia)
        self.tuning = tuning or EstimatorTuning()
        self._phi = None
        self.reset()

    def reset(self) -> None:
        n = len(self.inertia)
        self.z = None
        self._e = np.zeros(n)

    def _matrices(self, sample_period: float) -> None:
        w = self.tuning.bandwidth
        a = np.array([[-3 * w, 1, 0], [-3 * w * w, 0, 1], [-w**3, 0, 0]])
        b = np.array([[3 * w, 0], [3 * w * w, 1], [w**3, 0]])  # inputs (theta, tau / I)
        # Zero-order-hold discretisation via the augmented matrix exponential.
        big = np.zeros((5, 5))
        big[:3, :3], big[:3, 3:] = a * sample_period, b * sample_period
        expm = _expm(big)
        self._phi, self._gamma = expm[:3, :3], expm[:3, 3:]

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        if self.z is None:
            self.z = np.vstack([theta, np.zeros_like(theta), np.zeros_like(theta)])
        self._theta = theta
        return self.inertia * self.z[2]

    def propagate(self, tau: np.ndarray, sample_period: float) -> None:
        if self._phi is None:
            self._matrices(sample_period)
        inputs = np.vstack([self._theta, tau / self.inertia])
        self.z = self._phi @ self.z + self._gamma @ inputs


class TimeDelayEstimator:
    """Time-delay estimation: zeta_hat_k = I theta_ddot_(k-1) - tau_(k-1).

    The disturbance one sample ago stands for the present one (Hsia and Gao, ICRA 1990;
    Youcef-Toumi and Ito, ASME J. DSMC 112, 1990). The acceleration comes from a
    critically damped second-order state-variable filter of the measured angle at w_o,
    and tau is passed through the same filter so that both carry the same lag.
    """

    name = "time_delay"

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        self.inertia = _diag(known_inertia)
        self.tuning = tuning or EstimatorTuning()
        self._phi = None
        self.reset()

    def reset(self) -> None:
        self.angle = None  # filter state (position, rate) of theta
        self.torque = None  # filter state (value, rate) of tau
        self._estimate = np.zeros(len(self.inertia))

    def _matrices(self, sample_period: float) -> None:
        w = self.tuning.bandwidth
        a = np.array([[0.0, 1.0], [-w * w, -2 * w]])
        b = np.array([[0.0], [w * w]])
        big = np.zeros((3, 3))
        big[:2, :2], big[:2, 2:] = a * sample_period, b * sample_period
        expm = _expm(big)
        self._phi, self._gamma = expm[:2, :2], expm[:2, 2]
        self._w = w

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        self._theta = theta
        if self.angle is None:
            self.angle = np.vstack([theta, np.zeros_like(theta)])
            self.torque = np.zeros_like(self.angle)
        return self._estimate.copy()

    def propagate(self, tau: np.ndarray, sample_period: float) -> None:
        if self._phi is None:
            self._matrices(sample_period)
        w = self._w
        # Filtered acceleration: x'' = w^2 (u - x) - 2 w x'.
        acc = w * w * (self._theta - self.angle[0]) - 2 * w * self.angle[1]
        self.angle = self._phi @ self.angle + np.outer(self._gamma, self._theta)
        tau_f = self.torque[0]
        self.torque = self._phi @ self.torque + np.outer(self._gamma, tau)
        self._estimate = self.inertia * acc - tau_f  # zeta = I theta_ddot - tau


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices)."""
    norm = np.max(np.sum(np.abs(m), axis=1))
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    a = m / 2**squarings
    out = np.eye(len(m))
    term = np.eye(len(m))
    for k in range(1, 20):
        term = term @ a / k
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


ESTIMATORS = {cls.name: cls for cls in (FilteredSuperTwisting, LevantDifferentiatorObserver,
                                        LinearESO, TimeDelayEstimator)}
