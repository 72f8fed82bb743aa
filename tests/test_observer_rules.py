"""The observers' parameter rules and laws against values worked out by hand.

Each rule is checked at its boundary (refused there, accepted just inside) with the message
naming the field, the value and what was expected; each law at points whose value follows
from its equation with pencil and paper.
"""

import math

import numpy as np
import pytest

from delta_pin import ParameterError
from delta_pin.observers import ObserverGains
from delta_pin.observers.adaptive_gain import AdaptiveGain
from delta_pin.observers.estimators import ESTIMATORS, EstimatorTuning

REFUSED = [
    (AdaptiveGain, "kt", 0.0, "a number in (0, 1) (Eq. (18))"),
    (AdaptiveGain, "kt", 1.0, "a number in (0, 1) (Eq. (18))"),
    (AdaptiveGain, "kt", -0.5, "a number in (0, 1) (Eq. (18))"),
    (AdaptiveGain, "e_max", 0.0, "a positive error bound in rad"),
    (AdaptiveGain, "e_max", math.inf, "a positive error bound in rad"),
    (AdaptiveGain, "e_max", -1.0, "a positive error bound in rad"),
    (ObserverGains, "lambda1", 0.0, "a positive finite gain"),
    (ObserverGains, "lambda2", -1.0, "a positive finite gain"),
    (ObserverGains, "rho", math.inf, "a positive finite gain"),
    (ObserverGains, "z2_form", "sign", "one of ('standard', 'as_printed')"),
]
ACCEPTED = [(AdaptiveGain, "kt", 0.999), (AdaptiveGain, "kt", 1e-6),
            (AdaptiveGain, "e_max", 1e-6), (ObserverGains, "lambda1", 0.5),
            (ObserverGains, "lambda2", 0.5), (ObserverGains, "rho", 0.5)]


@pytest.mark.parametrize("cls, field, value, expected", REFUSED)
def test_a_bad_value_is_refused_with_its_name_and_the_rule(cls, field, value, expected):
    with pytest.raises(ParameterError) as caught:
        cls(**{field: value})
    assert str(caught.value) == f"{field}={value!r} is invalid: expected {expected}"


@pytest.mark.parametrize("cls, field, value", ACCEPTED)
def test_a_value_just_inside_the_rule_is_accepted(cls, field, value):
    assert getattr(cls(**{field: value}), field) == value


def test_the_adaptive_gain_follows_eq_18():
    """k = 1 - (1 - kt) |e| / e_max in [kt, 1]: with kt = 0.2 and e_max = 0.5 rad, k is 1 at
    e = 0, 0.6 at |e| = 0.25 rad, 0.2 from |e| = 0.5 rad on."""
    gain = AdaptiveGain(kt=0.2, e_max=0.5)
    e = np.array([0.0, -0.25, 0.25, 0.5, -2.0, 0.125])
    np.testing.assert_allclose(gain(e), [1.0, 0.6, 0.6, 0.2, 0.2, 0.8], rtol=1e-15)
    assert np.array_equal(AdaptiveGain(enabled=False)(e), np.ones(6))


def test_the_papers_condition_15():
    """lambda2 > rho + 2 rho^2 / lambda1^2 (with lambda1 > 0): at lambda1 = 50, rho = 100 the
    bound is 100 + 20000 / 2500 = 108."""
    assert ObserverGains(lambda1=50, lambda2=108.01, rho=100).paper_condition_holds()
    assert not ObserverGains(lambda1=50, lambda2=108.0, rho=100).paper_condition_holds()
    gains = ObserverGains(lambda1=50, lambda2=5000, rho=100)
    # rho + 2 rho^2 / 2500 = 5000 at rho = (-2500 + sqrt(2500^2 + 8 * 2500 * 5000)) / 4
    # = 1951.94: 1951.9 gives 4999.8, 1952 gives 5000.2.
    assert gains.paper_condition_holds(1951.9) and not gains.paper_condition_holds(1952.0)
    assert gains.paper_condition_holds()  # its own rho, 100


def test_the_esos_estimation_error_obeys_its_triple_pole():
    """With no input, the error e_k = (Phi - L c)^k e_0 of a system whose characteristic
    polynomial is (z - beta)^3 satisfies e_(k+3) = 3 beta e_(k+2) - 3 beta^2 e_(k+1)
    + beta^3 e_k (Cayley-Hamilton), here for the disturbance component, started from a
    wrong disturbance estimate of 2 rad/s^2 and the position right. A model that is not
    the plant's (a coefficient of Phi or Gamma off) leaves a forced part that breaks it."""
    inertia = np.full(3, 5e-3)
    period, bandwidth = 1e-3, 236.4
    est = ESTIMATORS["linear_eso"](np.diag(inertia), EstimatorTuning(bandwidth=bandwidth))
    est.reset(period)
    accel = 2.0  # the true zeta / I [rad/s^2]; the ESO starts at 0
    theta, rate, errors, position = np.zeros(3), np.zeros(3), [], []
    for _ in range(40):
        errors.append(est.estimate(theta.copy()) / inertia - accel)
        position.append(est.z[0] - theta)  # the estimate of theta before this sample's
        est.propagate(np.zeros(3))
        theta, rate = theta + period * rate + 0.5 * period**2 * accel, rate + period * accel
    beta = math.exp(-bandwidth * period)
    for e in (np.array(errors)[:, 0], np.array(position)[1:, 0]):
        residual = e[3:] - 3 * beta * e[2:-1] + 3 * beta**2 * e[1:-2] - beta**3 * e[:-3]
        assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(e))


def test_an_eso_started_on_the_true_state_stays_on_it():
    """Its model is the plant's exact sampling while zeta is constant: from the true state
    (theta, theta_dot, zeta / I) the innovation is zero at every sample, whatever the
    torque, so the estimate never moves. A wrong entry of Phi or Gamma predicts another
    angle, and the innovation moves the estimate at once."""
    inertia = np.array([4e-3, 5e-3, 6e-3])
    zeta = np.array([0.3, -0.2, 0.1])
    period = 1e-3
    est = ESTIMATORS["linear_eso"](np.diag(inertia), EstimatorTuning())
    est.reset(period)
    theta, rate = np.array([0.4, -0.3, 0.6]), np.array([1.0, -2.0, 0.5])
    est.estimate(theta.copy())
    est.z = np.vstack([theta, rate, zeta / inertia])
    worst = 0.0
    for k in range(300):
        worst = max(worst, float(np.max(np.abs(est.estimate(theta.copy()) - zeta))))
        tau = 0.2 * np.sin(0.05 * k + np.arange(3))
        est.propagate(tau)
        acc = (tau + zeta) / inertia
        theta, rate = theta + period * rate + 0.5 * period**2 * acc, rate + period * acc
    assert worst < 1e-12


# --- the super-twisting gain conditions, against their closed forms ----------------------

L1, L2, RHO = 50.0, 5000.0, 100.0
#: The conditions' bounds are found by bisection and a log grid; they meet the closed forms
#: to this relative precision.
BOUND_REL = 1e-9


def _closed_forms(l1, l2, rho):
    """Solved by hand from each condition:
    Eq. (15):     l2 > rho + 2 rho^2 / l1^2
        rho_max = (-l1^2 + sqrt(l1^4 + 8 l1^2 l2)) / 4, min l2 = rho + 2 rho^2 / l1^2,
        min l1 = rho sqrt(2 / (l2 - rho));
    Levant 1998:  l2 > rho, l1^2 >= 4 rho (l2 + rho) / (l2 - rho)
        min l2 = rho (l1^2 + 4 rho) / (l1^2 - 4 rho) (l1^2 > 4 rho),
        min l1 = 2 sqrt(rho (l2 + rho) / (l2 - rho));
    Davila 2005:  l2 > rho, l1 > sqrt(2 / (l2 - rho)) (l2 + rho)
        min l1 = sqrt(2 / (l2 - rho)) (l2 + rho)."""
    return {
        "paper_eq15": {"rho_max": (-l1**2 + math.sqrt(l1**4 + 8 * l1**2 * l2)) / 4,
                       "min_l2": rho + 2 * rho**2 / l1**2,
                       "min_l1": rho * math.sqrt(2 / (l2 - rho))},
        "levant_1998": {"min_l2": rho * (l1**2 + 4 * rho) / (l1**2 - 4 * rho),
                        "min_l1": 2 * math.sqrt(rho * (l2 + rho) / (l2 - rho))},
        "davila_2005": {"min_l1": math.sqrt(2 / (l2 - rho)) * (l2 + rho)},
    }


def test_the_gain_conditions_meet_their_closed_forms():
    from delta_pin.observers.gain_conditions import assess_gains

    found = {a.condition: a for a in assess_gains(L1, L2, RHO)}
    expected = _closed_forms(L1, L2, RHO)
    assert set(found) == set(expected)
    for name, values in expected.items():
        a = found[name]
        assert a.source  # each names the publication it comes from
        if "rho_max" in values:
            assert a.rho_max == pytest.approx(values["rho_max"], rel=BOUND_REL)
            assert a.margin == pytest.approx(values["rho_max"] / RHO, rel=BOUND_REL)
        assert a.min_lambda1_for_lambda2 == pytest.approx(values["min_l1"], rel=BOUND_REL)
        if "min_l2" in values:
            assert a.min_lambda2_for_lambda1 == pytest.approx(values["min_l2"], rel=BOUND_REL)
    assert found["paper_eq15"].holds and found["levant_1998"].holds
    assert not found["davila_2005"].holds  # l1 = 50 is far below its 1000.1


@pytest.mark.parametrize("field", ["l1", "l2", "rho"])
def test_the_gain_assessment_refuses_a_bad_value(field):
    from delta_pin.observers.gain_conditions import assess_gains, levant_2003_setting

    for bad in (0.0, -1.0, math.inf):
        args = {"l1": L1, "l2": L2, "rho": RHO, field: bad}
        name = {"l1": "lambda1", "l2": "lambda2", "rho": "rho"}[field]
        with pytest.raises(ParameterError, match=rf"^{name}={bad!r} is invalid: expected a "
                                                 r"positive finite number"):
            assess_gains(args["l1"], args["l2"], args["rho"])
    with pytest.raises(ParameterError, match=r"^rho=0.0 is invalid: expected a positive "
                                             r"finite bound \[rad/s\^2\]$"):
        levant_2003_setting(0.0)
    assert levant_2003_setting(0.5) == pytest.approx((1.5 * math.sqrt(0.5), 0.55))
    assert len(assess_gains(0.5, 0.5, 0.5)) == 3  # values under 1 are allowed


def test_the_inertia_helper_names_what_it_refuses():
    from delta_pin.observers.base import diagonal_inertia

    assert diagonal_inertia([1, 2, 3]).dtype == float
    for bad, expected in (
            (np.array([[1.0, 0.5], [0.5, 1.0]]), "known_inertia=[[1.0, 0.5], [0.5, 1.0]] is "
                                                 "invalid: expected a diagonal matrix"),
            (np.ones((3, 2)), "known_inertia=[[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]] is invalid: "
                              "expected a diagonal matrix"),
            ([1.0, -1.0, 1.0], "known_inertia=[1.0, -1.0, 1.0] is invalid: expected positive "
                               "inertias: a scalar, one per joint, or a diagonal matrix")):
        with pytest.raises(ParameterError) as caught:
            diagonal_inertia(bad)
        assert str(caught.value) == expected


@pytest.mark.parametrize("form", ["standard", "as_printed"])
def test_an_observer_on_the_measurement_injects_nothing(form):
    """x1_hat = theta: x1~ = 0, so z1 = z2 = 0 in either form (sign(0) = 0) and the estimate
    is zero, not a 0/0."""
    from delta_pin.observers import SuperTwistingObserver

    obs = SuperTwistingObserver(np.full(3, 4e-3), ObserverGains(z2_form=form, x1_hat0=0.0))
    assert np.array_equal(obs.estimate(np.zeros(3)), np.zeros(3))
    assert np.array_equal(obs.z1, np.zeros(3)) and np.array_equal(obs.z2, np.zeros(3))


def test_condition_15_for_a_small_lambda1():
    """lambda1 = 0.5, rho = 0.01: the bound is 0.01 + 2e-4 / 0.25 = 0.0108 < lambda2 = 1."""
    assert ObserverGains(lambda1=0.5, lambda2=1.0, rho=0.01).paper_condition_holds()


def test_the_gain_conditions_for_small_gains():
    """l1 = 0.5, l2 = 1 (and rho = 0.25): Eq. (15)'s rho_max = (-0.25 + sqrt(0.0625 + 8 * 0.25))
    / 4 = 0.29653, below 1; the bounds hold for gains and bounds under 1 as well."""
    from delta_pin.observers.gain_conditions import assess_gains

    found = {a.condition: a for a in assess_gains(0.5, 1.0, 0.25)}
    expected = (-0.25 + math.sqrt(0.0625 + 2.0)) / 4
    assert found["paper_eq15"].rho_max == pytest.approx(expected, rel=BOUND_REL)
    assert found["paper_eq15"].holds  # 1 > 0.25 + 2 * 0.0625 / 0.25 = 0.75
    closed = _closed_forms(0.5, 1.0, 0.25)["paper_eq15"]
    assert found["paper_eq15"].min_lambda2_for_lambda1 == pytest.approx(closed["min_l2"],
                                                                        rel=BOUND_REL)


def test_a_bound_below_the_search_grid_is_its_first_point():
    """Eq. (15) with rho = 1 and l2 = 1e13 needs l1 > sqrt(2 / (1e13 - 1)) = 4.5e-7, below
    the search's first point (1e-6 of its scale sqrt(rho) = 1): that point is returned, and
    the condition holds there."""
    from delta_pin.observers.gain_conditions import min_lambda1, paper_eq15

    found = min_lambda1("paper_eq15", 1e13, 1.0)
    assert found == pytest.approx(1e-6, rel=1e-12)
    assert paper_eq15(found, 1e13, 1.0)


def test_a_reset_observer_shows_float_zeros_and_refuses_the_wrong_number_of_joints():
    """After a reset the injections are zero (nothing has been measured) and every state
    reads as a float array, even when set from integers; angles or torques for another
    number of joints are refused rather than cut to the shorter length, on the observer
    and on the virtual sensor's joint-by-joint update."""
    from delta_pin.controllers import VirtualSensorController
    from delta_pin.observers import SuperTwistingObserver

    obs = SuperTwistingObserver(np.full(3, 4e-3), ObserverGains(x1_hat0=0.25, x2_hat0=-1.0))
    obs.reset(1e-3)
    obs.estimate(np.array([0.3, 0.1, 0.2]))
    obs.propagate(np.ones(3))
    obs.reset(1e-3)
    assert np.array_equal(obs.z1, np.zeros(3)) and np.array_equal(obs.z2, np.zeros(3))
    assert obs.x1_hat.tolist() == [0.25] * 3 and obs.x2_hat.tolist() == [-1.0] * 3
    obs.x1_hat = np.array([1, 2, 3])
    assert obs.x1_hat.dtype == np.float64 and obs.x1_hat.tolist() == [1.0, 2.0, 3.0]
    obs.z2 = [0.5, 0, 2]  # each state its own list
    assert obs.z2.tolist() == [0.5, 0.0, 2.0] and obs.z1.tolist() == [0.0] * 3
    # On the class, each state is its documented descriptor (help() and the docs read it).
    assert "position estimate" in SuperTwistingObserver.x1_hat.__doc__
    assert "second injection" in SuperTwistingObserver.z2.__doc__
    for bad in (np.zeros(2), np.zeros(4)):
        with pytest.raises(ValueError):
            obs.estimate(bad)
    obs.estimate(np.zeros(3))
    for bad in (np.zeros(2), np.zeros(4)):
        with pytest.raises(ValueError):
            obs.propagate(bad)
    ctl = VirtualSensorController(np.full(3, 4e-3))
    ctl.reset(1e-3)
    for theta, theta_d in ((np.zeros(2), np.zeros(3)), (np.zeros(3), np.zeros(2))):
        with pytest.raises(ValueError):
            ctl.update(0.0, theta, theta_d, np.zeros(3), np.zeros(3))


def test_the_published_conditions_at_their_bounds():
    """At equality, in exact floats: Levant (1998) asks l1^2 >= 4 rho (l2 + rho) / (l2 - rho),
    which l1 = 2, l2 = 1.5, rho = 0.5 meets (4 = 4); Davila, Fridman and Levant (2005) ask
    l1 > sqrt(2 / (l2 - rho)) (l2 + rho), which l1 = 3, l2 = 2.5, rho = 0.5 misses (3 = 3)."""
    from delta_pin.observers.gain_conditions import davila_2005, levant_1998

    assert levant_1998(2.0, 1.5, 0.5) and not levant_1998(1.9999999, 1.5, 0.5)
    assert not davila_2005(3.0, 2.5, 0.5) and davila_2005(3.0000001, 2.5, 0.5)
