import numpy as np
import pytest

from delta_pin.observers import ObserverGains, SuperTwistingObserver
from delta_pin.observers.estimators import ESTIMATORS, EstimatorTuning

INERTIA = np.array([4e-3, 5e-3, 6e-3])
ZETA = np.array([0.3, -0.2, 0.1])  # N m, constant
PERIOD = 1e-3


def _double_integrator(estimator, seconds=2.0):
    """I theta_ddot = tau + zeta, stepped exactly under a zero-order hold of tau."""
    theta = np.zeros(3)
    rate = np.zeros(3)
    estimator.reset()
    out = []
    for k in range(int(seconds / PERIOD)):
        zeta_hat = estimator.estimate(theta.copy())
        # A stabilising PD (30 rad/s, critically damped) on the estimator-free loop, so the
        # joints stay near zero, plus a sine to excite them.
        tau = (0.05 * np.sin(2 * np.pi * 1.5 * k * PERIOD + np.arange(3))
               - INERTIA * (900.0 * theta + 60.0 * rate))
        estimator.propagate(tau, PERIOD)
        acc = (tau + ZETA) / INERTIA
        theta = theta + PERIOD * rate + 0.5 * PERIOD**2 * acc
        rate = rate + PERIOD * acc
        out.append(zeta_hat)
    return np.array(out)


@pytest.mark.parametrize("name, tolerance", [
    ("linear_eso", 1e-6),  # exact sampled model: converges to the constant
    ("time_delay", 1e-6),  # exact one-sample estimate, unit-gain filter
    ("levant_third_order", 2e-2),  # sliding modes chatter at the sample period
    ("sto_filtered", 2e-2),
])
def test_estimator_finds_a_constant_disturbance(name, tolerance):
    est = ESTIMATORS[name](np.diag(INERTIA), EstimatorTuning())
    zeta_hat = _double_integrator(est)
    late = np.mean(zeta_hat[-500:], axis=0)
    np.testing.assert_allclose(late, ZETA, atol=tolerance * 10, rtol=tolerance)


def test_paper_observer_standard_form_averages_to_the_disturbance():
    obs = SuperTwistingObserver(np.diag(INERTIA), ObserverGains(z2_form="standard",
                                                               x1_hat0=0.0))
    zeta_hat = _double_integrator(obs)
    # zeta_hat = I z2 switches between +-I lambda2; its mean is the equivalent injection.
    # A 1000-sample mean of a +-I lambda2 switch resolves 2 I lambda2 / 1000 (0.06 N m on
    # joint 3), and the sampled observer limit-cycles about the surface: hence the bound.
    np.testing.assert_allclose(np.abs(zeta_hat[-1]), 5000 * INERTIA, rtol=1e-12)
    np.testing.assert_allclose(np.mean(zeta_hat[-1000:], axis=0), ZETA, atol=0.15)


def test_tuning_refuses_bad_values():
    from delta_pin import ParameterError

    with pytest.raises(ParameterError, match="bandwidth"):
        EstimatorTuning(bandwidth=-1.0)
