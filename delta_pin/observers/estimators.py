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
import scipy.linalg

from ..declarations import param
from ..exceptions import ParameterError
from .base import Estimator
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

    bandwidth: float = param(3.0 * math.sqrt(25.0 / 4.02576e-3), "rad/s", (1.0, 1e5),
                             "the estimator's bandwidth w_o", "log", (30.0, 2000.0))
    rho: float = param(5000.0, "rad/s^2", (1e-3, 1e9), "design bound on |zeta / I| (the "
                       "sliding-mode gains follow)", "log", (100.0, 1e5))

    def __post_init__(self) -> None:
        for name in ("bandwidth", "rho"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a positive finite number")


class FilteredSuperTwisting(SuperTwistingObserver):
    """Standard super-twisting observer, zeta_hat = I LPF(z2): the equivalent injection.

    The switching injection z2 = l2 sign(x1~) averages to zeta / I on the sliding surface;
    a first-order low-pass filter at w_o recovers it (Davila, Fridman and Levant, IEEE TAC
    50(11), 2005, Sec. IV). Gains: Levant's l1 = 1.5 sqrt(rho), l2 = 1.1 rho (Int. J.
    Control 76(9/10), 2003).
    """

    name = "sto_filtered"
    parameters = EstimatorTuning
    summary = ("standard super-twisting observer, low-pass equivalent injection "
               "(Davila et al. 2005)")
    tunable = ("bandwidth", "rho")

    def native_parameters(self) -> dict[str, object] | None:
        if type(self) is not FilteredSuperTwisting:
            return None
        t = self.tuning
        return {"kind": "sto_filtered", "bandwidth": t.bandwidth, "rho": t.rho}

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        self.tuning = tuning or EstimatorTuning()
        rho = self.tuning.rho
        gains = ObserverGains(lambda1=1.5 * math.sqrt(rho), lambda2=1.1 * rho, rho=rho,
                              z2_form="standard", x1_hat0=0.0)
        super().__init__(known_inertia, gains)
        self.filtered = np.zeros(len(self.inertia))

    def reset(self, sample_period: float) -> None:
        super().reset(sample_period)
        self.filtered = np.zeros(len(self.inertia))
        # The exact discretisation of 1 / (s / w_o + 1) at this run's period.
        self._alpha = 1.0 - math.exp(-self.tuning.bandwidth * sample_period)

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        super().estimate(theta)
        return self.inertia * self.filtered

    def propagate(self, tau: np.ndarray) -> None:
        self.filtered = self.filtered + self._alpha * (self.z2 - self.filtered)
        super().propagate(tau)


class LevantDifferentiatorObserver(Estimator):
    """Third-order sliding-mode observer: Levant's robust exact differentiator form.

    With e = x1_hat - theta:
        x1_hat' = x2_hat - 3 L^(1/3) |e|^(2/3) sign(e)
        x2_hat' = tau / I + x3_hat - 1.5 L^(2/3) |e|^(1/3) sign(e)
        x3_hat' = -1.1 L sign(e)
    and zeta_hat = I x3_hat, a continuous state (Levant, Int. J. Control 76(9/10), 2003,
    coefficients 3, 1.5, 1.1). L bounds |d(zeta / I)/dt|. Friction switching makes the true
    bound enormous, and x3_hat then chatters by 1.1 L T a sample, so a smaller L chatters
    less. The rule L = rho w_o / 100 is about the smallest L that still bounds the rate of
    zeta / I on the paper's circle (a swing of about rho at 0.5 Hz); the sweep behind it is
    in docs/explanation/comparison-study.md. It is applied unchanged everywhere. Explicit
    Euler at the sample period.
    """

    name = "levant_third_order"
    parameters = EstimatorTuning
    summary = "third-order sliding-mode observer (Levant 2003)"
    tunable = ("bandwidth", "rho")

    def native_parameters(self) -> dict[str, object] | None:
        if type(self) is not LevantDifferentiatorObserver:
            return None
        t = self.tuning
        return {"kind": "levant_third_order", "bandwidth": t.bandwidth, "rho": t.rho}

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        super().__init__(known_inertia)
        self.tuning = tuning or EstimatorTuning()
        self.lipschitz = self.tuning.rho * self.tuning.bandwidth / 100.0
        self.x1_hat = None

    def reset(self, sample_period: float) -> None:
        self.start(sample_period)
        n = len(self.inertia)
        self.x1_hat = None
        self.x2_hat = np.zeros(n)
        self.x3_hat = np.zeros(n)

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        if self.x1_hat is None:
            self.x1_hat = theta.copy()
        self._e = self.x1_hat - theta
        return self.inertia * self.x3_hat

    def propagate(self, tau: np.ndarray) -> None:
        sample_period = self.sample_period
        el, e = self.lipschitz, self._e
        s = np.sign(e)
        a = np.abs(e)
        x2, x3 = self.x2_hat, self.x3_hat
        self.x1_hat = self.x1_hat + sample_period * (x2 - 3.0 * el ** (1 / 3) * a ** (2 / 3) * s)
        self.x2_hat = x2 + sample_period * (tau / self.inertia + x3
                                            - 1.5 * el ** (2 / 3) * a ** (1 / 3) * s)
        self.x3_hat = x3 - sample_period * 1.1 * el * s


class _LinearEstimator(Estimator):
    """Shared by the estimators built from linear filters discretised by zero-order hold.

    :meth:`reset` makes the discretisation anew for the run's period, then the state
    (:meth:`_clear`): a run at another period never keeps an old period's matrices.
    """

    parameters = EstimatorTuning

    def __init__(self, known_inertia: np.ndarray, tuning: EstimatorTuning | None = None
                 ) -> None:
        super().__init__(known_inertia)
        self.tuning = tuning or EstimatorTuning()

    def reset(self, sample_period: float) -> None:
        """Back to the start for a run sampled every ``sample_period`` [s]."""
        self.start(sample_period)
        self._matrices(sample_period)
        self._clear()

    def _matrices(self, sample_period: float) -> None:
        """The filter's matrices at this period."""
        raise NotImplementedError

    def _clear(self) -> None:
        """The state at the start (the first measurement initialises the filter)."""
        raise NotImplementedError

    def _discretise(self, a: np.ndarray, b: np.ndarray, sample_period: float) -> None:
        """X' = a x + b u held over a period: x+ = phi x + gamma u (augmented exponential)."""
        n, m = b.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = a * sample_period, b * sample_period
        expm = scipy.linalg.expm(big)
        self._phi, self._gamma = expm[:n, :n], expm[:n, n:]


class LinearESO(_LinearEstimator):
    """Linear extended-state observer (ADRC), bandwidth-parameterised, in discrete time.

    Per joint the model is the chain theta, theta_dot, zeta / I with b0 = 1 / I. Its
    zero-order-hold sampling x+ = Phi x + Gamma tau / I is exact while zeta is constant over
    a period, and the observer x_hat+ = Phi x_hat + Gamma tau / I + L (theta - x_hat_1) has
    its three poles at exp(-w_o T), the discrete image of Gao's (s + w_o)^3 ("Scaling and
    bandwidth-parameterization based controller tuning", ACC 2003; discrete form after
    Miklosovic, Radke and Gao, ACC 2006). zeta_hat = I x_hat_3.
    """

    name = "linear_eso"
    summary = "linear extended-state observer (ADRC, Gao)"
    tunable = ("bandwidth",)

    def native_parameters(self) -> dict[str, object] | None:
        if type(self) is not LinearESO:
            return None
        t = self.tuning
        return {"kind": "linear_eso", "bandwidth": t.bandwidth}

    def _clear(self) -> None:
        self.z = None  # the first measurement initialises it (and _theta)

    def _matrices(self, sample_period: float) -> None:
        t = sample_period
        self._phi = np.array([[1.0, t, t * t / 2], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
        self._gamma = np.array([t * t / 2, t, 0.0])
        # Ackermann: L = p(Phi) O^-1 e3 with p(z) = (z - beta)^3, O = [C; C Phi; C Phi^2].
        beta = math.exp(-self.tuning.bandwidth * t)
        eye = np.eye(3)
        p_phi = np.linalg.matrix_power(self._phi - beta * eye, 3)
        c = np.array([1.0, 0.0, 0.0])
        obs = np.vstack([c, c @ self._phi, c @ self._phi @ self._phi])
        self._gain = p_phi @ np.linalg.solve(obs, eye[:, 2])

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        if self.z is None:
            self.z = np.vstack([theta, np.zeros_like(theta), np.zeros_like(theta)])
        self._theta = theta
        return self.inertia * self.z[2]

    def propagate(self, tau: np.ndarray) -> None:
        innovation = self._theta - self.z[0]
        self.z = (self._phi @ self.z + np.outer(self._gamma, tau / self.inertia)
                  + np.outer(self._gain, innovation))


class TimeDelayEstimator(_LinearEstimator):
    """Time-delay estimation: the disturbance one sample ago stands for the present one.

    Under a zero-order hold the sampled double integrator gives exactly
    theta_k - 2 theta_(k-1) + theta_(k-2) = T^2 (a_(k-1) + a_(k-2)) / 2 with
    a = (tau + zeta) / I, so the raw estimate
    zeta_raw = I (theta_k - 2 theta_(k-1) + theta_(k-2)) / T^2 - (tau_(k-1) + tau_(k-2)) / 2
    is exact for a constant zeta (Hsia and Gao, ICRA 1990; Youcef-Toumi and Ito, ASME J.
    DSMC 112, 1990). It amplifies angle noise by I sqrt(6) / T^2, so it is passed through
    a critically damped second-order low-pass filter at w_o (unit gain at zero frequency).
    """

    name = "time_delay"
    summary = "time-delay estimation (Hsia; Youcef-Toumi and Ito)"
    tunable = ("bandwidth",)

    def native_parameters(self) -> dict[str, object] | None:
        if type(self) is not TimeDelayEstimator:
            return None
        t = self.tuning
        return {"kind": "time_delay", "bandwidth": t.bandwidth}

    def _clear(self) -> None:
        self._angles: list[np.ndarray] = []
        self._torques: list[np.ndarray] = []
        self.filter_state = None
        self._estimate = np.zeros(len(self.inertia))

    def _matrices(self, sample_period: float) -> None:
        w = self.tuning.bandwidth
        a = np.array([[0.0, 1.0], [-w * w, -2 * w]])
        self._discretise(a, np.array([[0.0], [w * w]]), sample_period)
        self._gamma = self._gamma[:, 0]

    def estimate(self, theta: np.ndarray) -> np.ndarray:
        self._angles = (self._angles + [theta.copy()])[-3:]
        return self._estimate.copy()

    def propagate(self, tau: np.ndarray) -> None:
        sample_period = self.sample_period
        if len(self._torques) == 2:  # then three angles are in (one more each sample)
            t0, t1, t2 = self._angles
            raw = (self.inertia * (t2 - 2 * t1 + t0) / sample_period**2
                   - 0.5 * (self._torques[0] + self._torques[1]))
            if self.filter_state is None:  # start from zero, like the other estimators: the
                self.filter_state = np.zeros((2, len(raw)))  # first raw value is mostly noise
            self.filter_state = self._phi @ self.filter_state + np.outer(self._gamma, raw)
            self._estimate = self.filter_state[0].copy()
        self._torques = (self._torques + [np.array(tau)])[-2:]


#: The built-in estimators by name; each becomes a controller kind (PD + the estimator) in
#: :mod:`delta_pin.controllers.compensated`.
ESTIMATORS: dict[str, type[Estimator]] = {cls.name: cls for cls in (
    FilteredSuperTwisting, LevantDifferentiatorObserver, LinearESO, TimeDelayEstimator)}
