import numpy as np
import pytest

from delta_pin.observers import ObserverGains, SuperTwistingObserver
from delta_pin.observers.estimators import ESTIMATORS, EstimatorTuning

INERTIA = np.array([4e-3, 5e-3, 6e-3])
ZETA = np.array([0.3, -0.2, 0.1])  # N m, constant
PERIOD = 1e-3


#: Where the joints are held: away from zero, so that a sign error on theta shows.
HOLD = np.array([0.4, -0.3, 0.6])


def _double_integrator(estimator, seconds=2.0):
    """I theta_ddot = tau + zeta, stepped exactly under a zero-order hold of tau."""
    theta = HOLD.copy()
    rate = np.zeros(3)
    estimator.reset(PERIOD)
    out = []
    for k in range(int(seconds / PERIOD)):
        zeta_hat = estimator.estimate(theta.copy())
        # A stabilising PD (30 rad/s, critically damped) on the estimator-free loop, so the
        # joints stay near HOLD, plus a sine to excite them.
        tau = (0.05 * np.sin(2 * np.pi * 1.5 * k * PERIOD + np.arange(3))
               - INERTIA * (900.0 * (theta - HOLD) + 60.0 * rate))
        estimator.propagate(tau)
        acc = (tau + ZETA) / INERTIA
        theta = theta + PERIOD * rate + 0.5 * PERIOD**2 * acc
        rate = rate + PERIOD * acc
        out.append(zeta_hat)
    return np.array(out)


#: The ESO's and the TDE's models are the plant's exact sampling for a constant zeta: their
#: errors decay as k exp(-w T k) (w T = 0.236), below 1e-100 after the first second, so
#: what is left is round-off: the TDE's I (theta_k - 2 theta_k-1 + theta_k-2) / T^2 turns
#: 1e-16 rad into about 1e-14 N m.
EXACT_TOL = 1e-9


@pytest.mark.parametrize("name", ["linear_eso", "time_delay"])
def test_the_linear_estimators_are_exact_for_a_constant_disturbance(name):
    """Every sample of the last half second, not an average: a wrong model term (a
    coefficient of Phi or Gamma, a torque from the wrong sample) leaves an error that
    follows the torque."""
    est = ESTIMATORS[name](np.diag(INERTIA), EstimatorTuning())
    zeta_hat = _double_integrator(est)
    assert np.max(np.abs(zeta_hat[-500:] - ZETA)) < EXACT_TOL


def test_the_sliding_mode_estimators_find_a_constant_disturbance():
    """They chatter at the sample period, and the mean of the last half second is bounded
    by that chatter: the third-order observer's I x3 moves by I 1.1 L T a sample and
    limit-cycles within half of it; the filtered STO's z2 switches by 2 I l2, which a
    500-sample mean resolves to 2 I l2 / 500."""
    tuning = EstimatorTuning()
    levant = ESTIMATORS["levant_third_order"](np.diag(INERTIA), tuning)
    bound = 0.5 * INERTIA * 1.1 * levant.lipschitz * PERIOD
    late = np.mean(_double_integrator(levant)[-500:], axis=0)
    assert np.all(np.abs(late - ZETA) < bound), (late - ZETA, bound)
    sto = ESTIMATORS["sto_filtered"](np.diag(INERTIA), tuning)
    bound = 2 * INERTIA * sto.gains.lambda2 / 500
    late = np.mean(_double_integrator(sto)[-500:], axis=0)
    assert np.all(np.abs(late - ZETA) < bound), (late - ZETA, bound)


def test_paper_observer_standard_form_averages_to_the_disturbance():
    obs = SuperTwistingObserver(np.diag(INERTIA), ObserverGains(z2_form="standard",
                                                               x1_hat0=0.0))
    zeta_hat = _double_integrator(obs)
    # zeta_hat = I z2 switches between +-I lambda2; its mean is the equivalent injection.
    # A 1000-sample mean of a +-I lambda2 switch resolves 2 I lambda2 / 1000 (0.06 N m on
    # joint 3), and the sampled observer limit-cycles about the surface: hence the bound.
    np.testing.assert_allclose(np.abs(zeta_hat[-1]), 5000 * INERTIA, rtol=1e-12)
    np.testing.assert_allclose(np.mean(zeta_hat[-1000:], axis=0), ZETA, atol=0.15)


@pytest.mark.parametrize("field", ["bandwidth", "rho"])
def test_tuning_refuses_bad_values(field):
    from delta_pin import ParameterError

    for bad in (-1.0, 0.0, float("inf"), float("nan")):
        with pytest.raises(ParameterError, match=f"{field}={bad} is invalid: expected a "
                                                 "positive finite number"):
            EstimatorTuning(**{field: bad})
    assert getattr(EstimatorTuning(**{field: 0.5}), field) == 0.5  # small is allowed


@pytest.mark.parametrize("name", sorted(ESTIMATORS) + ["paper"])
def test_the_inertia_may_be_a_scalar_a_vector_or_a_diagonal_matrix(name):
    from delta_pin import ParameterError

    make = (lambda i: SuperTwistingObserver(i)) if name == "paper" else ESTIMATORS[name]
    runs = [_double_integrator(make(form), seconds=0.2)
            for form in (np.diag(INERTIA), INERTIA, list(INERTIA))]
    assert all(np.array_equal(runs[0], r) for r in runs[1:])
    equal = [_double_integrator(make(form), seconds=0.2)
             for form in (5e-3, np.full(3, 5e-3), np.diag(np.full(3, 5e-3)))]
    assert all(np.array_equal(equal[0], r) for r in equal[1:])
    for bad in (np.ones((3, 3)), [1.0, -1.0, 1.0], 0.0):
        with pytest.raises(ParameterError, match="known_inertia="):
            make(bad)


@pytest.mark.parametrize("bandwidth", [50.0, 236.4, 900.0])
def test_the_filtered_sto_low_pass_is_the_sampled_first_order_lag(bandwidth, monkeypatch):
    """1 / (s / w + 1) under a constant input u: y(t) = u (1 - exp(-w t)), exactly at the
    samples for the exact discretisation. The observer itself is held still, so z2 is the
    filter's constant input."""
    monkeypatch.setattr(SuperTwistingObserver, "propagate", lambda self, tau: None)
    est = ESTIMATORS["sto_filtered"](np.diag(INERTIA), EstimatorTuning(bandwidth=bandwidth))
    est.reset(PERIOD)
    est.z2 = np.array([1.0, -2.0, 0.5])
    for k in range(1, 41):
        est.propagate(np.zeros(3))
        np.testing.assert_allclose(est.filtered,
                                   est.z2 * (1 - np.exp(-bandwidth * k * PERIOD)),
                                   rtol=1e-12, atol=0)


def test_the_third_order_observer_steps_levants_differentiator():
    """One explicit-Euler step of Levant's third-order differentiator in its non-recursive
    form with the input-driven second state (Levant, Int. J. Control 76(9/10), 2003; the
    coefficients 3, 1.5, 1.1 of his Eq. for n = 2), written here from the source:
    with e = x1 - theta,
        x1' = x2 - 3 L^(1/3) |e|^(2/3) sign(e)
        x2' = tau / I + x3 - 1.5 L^(2/3) |e|^(1/3) sign(e)
        x3' = -1.1 L sign(e),
    from random states, for both signs of e."""
    rng = np.random.default_rng(4)
    est = ESTIMATORS["levant_third_order"](np.diag(INERTIA), EstimatorTuning())
    lip = est.lipschitz
    for _ in range(20):
        x1, x2, x3 = rng.normal(size=(3, 3)) * [[0.1], [2.0], [50.0]]
        theta, tau = rng.normal(size=3) * 0.1, rng.normal(size=3)
        est.reset(PERIOD)
        est.estimate(x1)  # the first measurement sets x1_hat
        est.x2_hat, est.x3_hat = x2.copy(), x3.copy()
        est.estimate(theta)
        est.propagate(tau)
        e = x1 - theta
        f1 = x2 - 3.0 * np.cbrt(lip) * np.abs(e) ** (2 / 3) * np.sign(e)
        f2 = tau / INERTIA + x3 - 1.5 * np.cbrt(lip) ** 2 * np.cbrt(np.abs(e)) * np.sign(e)
        f3 = -1.1 * lip * np.sign(e)
        np.testing.assert_allclose(est.x1_hat, x1 + PERIOD * f1, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(est.x2_hat, x2 + PERIOD * f2, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(est.x3_hat, x3 + PERIOD * f3, rtol=1e-13, atol=1e-12)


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
    est.reset(PERIOD)
    est.estimate(np.zeros(3))
    est.propagate(np.zeros(3))
    error_map = est._phi - np.outer(est._gain, [1.0, 0.0, 0.0])
    beta = np.exp(-bandwidth * PERIOD)
    np.testing.assert_allclose(np.poly(error_map), [1.0, -3 * beta, 3 * beta**2, -beta**3],
                               rtol=0, atol=POLE_COEFFICIENT_TOL)


@pytest.mark.parametrize("bandwidth", [50.0, 236.4, 900.0])
def test_the_tde_filter_has_a_double_pole_at_exp_minus_w_t(bandwidth):
    """Its critically damped low-pass w^2 / (s + w)^2, sampled exactly: (z - exp(-w T))^2,
    and unit gain at zero frequency (a constant disturbance passes unchanged)."""
    est = ESTIMATORS["time_delay"](np.diag(INERTIA), EstimatorTuning(bandwidth=bandwidth))
    est.reset(PERIOD)
    est.estimate(np.zeros(3))
    est.propagate(np.zeros(3))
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
    # It starts at theta = 0, not the paper's 0.5 rad, and records the rho it was built for.
    assert sto.gains.x1_hat0 == 0.0 and sto.gains.rho == rho
    assert sto.gains.lambda1 == pytest.approx(1.5 * rho**0.5, rel=1e-12)
    assert sto.gains.lambda2 == pytest.approx(1.1 * rho, rel=1e-12)
    assert sto.gains.z2_form == "standard"
    levant = ESTIMATORS["levant_third_order"](np.diag(INERTIA), tuning)
    assert levant.lipschitz == pytest.approx(rho * 236.4 / 100.0, rel=1e-12)
