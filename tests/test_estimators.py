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


#: Coefficients of a characteristic polynomial, against their definition.
POLE_COEFFICIENT_TOL = 1e-9


@pytest.mark.parametrize("bandwidth", [50.0, 236.4, 900.0])
def test_the_eso_error_has_a_triple_pole_at_exp_minus_w_t(bandwidth):
    """(s + w)^3 sampled at T: the observer error e+ = (Phi - L c) e has (z - exp(-w T))^3.

    The characteristic polynomial's coefficients are compared (a triple root itself is
    only known to about the cube root of round-off); a factor of two in w moves them by
    far more than the bound.
    """
    est = ESTIMATORS["linear_eso"](np.diag(INERTIA), EstimatorTuning(bandwidth=bandwidth))
    est.estimate(np.zeros(3))
    est.propagate(np.zeros(3), PERIOD)
    error_map = est._phi - np.outer(est._gain, [1.0, 0.0, 0.0])
    beta = np.exp(-bandwidth * PERIOD)
    np.testing.assert_allclose(np.poly(error_map), [1.0, -3 * beta, 3 * beta**2, -beta**3],
                               rtol=0, atol=POLE_COEFFICIENT_TOL)


@pytest.mark.parametrize("bandwidth", [50.0, 236.4, 900.0])
def test_the_tde_filter_has_a_double_pole_at_exp_minus_w_t(bandwidth):
    """Its critically damped low-pass w^2 / (s + w)^2, sampled exactly: (z - exp(-w T))^2,
    and unit gain at zero frequency (a constant disturbance passes unchanged)."""
    est = ESTIMATORS["time_delay"](np.diag(INERTIA), EstimatorTuning(bandwidth=bandwidth))
    est.estimate(np.zeros(3))
    est.propagate(np.zeros(3), PERIOD)
    beta = np.exp(-bandwidth * PERIOD)
    np.testing.assert_allclose(np.poly(est._phi), [1.0, -2 * beta, beta**2], rtol=0,
                               atol=POLE_COEFFICIENT_TOL)
    dc = np.linalg.solve(np.eye(2) - est._phi, est._gamma)[0]
    assert dc == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("rho", [300.0, 5000.0])
def test_the_sliding_mode_gains_are_the_published_ones(rho):
    """Super-twisting: Levant's (1.5 sqrt(rho), 1.1 rho) (Int. J. Control 2003); the
    third-order observer: L = rho w_o / 100, the rule the README derives. Values typed from
    the sources, so a factor of two in any gain fails."""
    tuning = EstimatorTuning(bandwidth=236.4, rho=rho)
    sto = ESTIMATORS["sto_filtered"](np.diag(INERTIA), tuning)
    assert sto.gains.lambda1 == pytest.approx(1.5 * rho**0.5, rel=1e-12)
    assert sto.gains.lambda2 == pytest.approx(1.1 * rho, rel=1e-12)
    assert sto.gains.z2_form == "standard"
    levant = ESTIMATORS["levant_third_order"](np.diag(INERTIA), tuning)
    assert levant.lipschitz == pytest.approx(rho * 236.4 / 100.0, rel=1e-12)
