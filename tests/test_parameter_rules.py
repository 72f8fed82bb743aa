"""The parameters' rules at their boundaries, and their scalings, against hand values."""

import math

import numpy as np
import pytest

from delta_pin import DeltaParameters, FrictionParameters, ParameterError

POSITIVE = ("upper_arm_length", "lower_arm_length", "base_radius", "platform_radius",
            "upper_arm_mass", "lower_arm_mass", "platform_mass", "elbow_mass", "gear_ratio")
NON_NEGATIVE = ("motor_inertia", "gravity", "payload_mass")


@pytest.mark.parametrize("field", POSITIVE)
def test_a_length_mass_or_ratio_must_be_positive(field):
    for bad in (0.0, -0.1, math.inf, math.nan):
        with pytest.raises(ParameterError, match=rf"^{field}={bad!r} is invalid: expected a "
                                                 "positive finite number"):
            DeltaParameters(**{field: bad})


@pytest.mark.parametrize("field", NON_NEGATIVE)
def test_inertia_gravity_and_payload_may_be_zero_but_not_negative(field):
    assert getattr(DeltaParameters(**{field: 0.0}), field) == 0.0
    with pytest.raises(ParameterError, match=rf"^{field}=-0.1 is invalid: expected a "
                                             "non-negative finite number"):
        DeltaParameters(**{field: -0.1})


def test_the_robot_must_assemble_with_its_arms_horizontal():
    """At theta = 0 the elbow is f + L_a - e = 0.1 + 0.18 - 0.055 = 0.225 m out from the
    platform joint, horizontally: a lower arm shorter than that cannot reach it."""
    assert DeltaParameters(lower_arm_length=0.2251).lower_arm_length == 0.2251
    with pytest.raises(ParameterError, match=r"^lower_arm_length=0.22 is invalid: expected "
                                             r"more than \|f \+ L_a - e\| = 0.225 m"):
        DeltaParameters(lower_arm_length=0.22)


def test_scaled_masses_scales_every_mass_and_nothing_else():
    p = DeltaParameters()
    q = p.scaled_masses(1.5)
    for name in ("upper_arm_mass", "lower_arm_mass", "platform_mass", "elbow_mass"):
        assert getattr(q, name) == pytest.approx(1.5 * getattr(p, name), rel=1e-15)
    for name in ("upper_arm_length", "motor_inertia", "gear_ratio", "payload_mass"):
        assert getattr(q, name) == getattr(p, name)
    assert p.scaled_masses(0.5).platform_mass == pytest.approx(0.098, rel=1e-15)
    for bad in (0.0, -1.0):
        with pytest.raises(ParameterError, match=rf"^factor={bad!r} is invalid: expected a "
                                                 "positive finite number"):
            p.scaled_masses(bad)


def test_friction_scaled_scales_the_levels_not_the_shape():
    f = FrictionParameters()
    g = f.scaled(1.5)
    for k in (1, 4, 6):
        assert getattr(g, f"gamma{k}") == pytest.approx(
            tuple(1.5 * x for x in getattr(f, f"gamma{k}")), rel=1e-15)
    for k in (2, 3, 5):
        assert getattr(g, f"gamma{k}") == getattr(f, f"gamma{k}")
    assert f.scaled(0.0).gamma4 == (0.0, 0.0, 0.0)  # frictionless is allowed
    with pytest.raises(ParameterError, match=r"^factor=-1.0 is invalid: expected a "
                                             "non-negative finite number"):
        f.scaled(-1.0)


def test_friction_round_trips_through_its_dictionary():
    f = FrictionParameters(gamma1=(0.1, 0.2, 0.3), gamma2=(5.0, 6.0, 7.0))
    d = f.as_dict()
    assert sorted(d) == [f"gamma{k}" for k in range(1, 7)]
    assert FrictionParameters.from_dict(d) == f


def test_friction_names_its_bad_values():
    with pytest.raises(ParameterError) as caught:
        FrictionParameters(gamma1=(0.1, 0.2))
    assert str(caught.value).startswith("gamma1..gamma6={'gamma1': (0.1, 0.2), 'gamma2': "
                                        "(10.0, 10.0, 10.0),")
    assert str(caught.value).endswith("is invalid: expected the same number of values (one "
                                      "per joint) in each")
    with pytest.raises(ParameterError) as caught:
        FrictionParameters(gamma4=())
    assert str(caught.value) == "gamma4=() is invalid: expected at least one value"
    with pytest.raises(ParameterError) as caught:
        FrictionParameters(gamma6=(0.9, -0.9, 0.9))
    assert str(caught.value) == ("gamma6[1]=-0.9 is invalid: expected a non-negative "
                                 "finite number")
    assert FrictionParameters().torque([1, 0, -1]).dtype == float  # integer rates are fine
    # Not numbers at all: named, not numpy's or float()'s own error.
    for bad in ("abc", None, {"a": 1}, [[0.1, 0.2], [0.3, 0.4]], [0.1, "x"]):
        with pytest.raises(ParameterError) as caught:
            FrictionParameters(gamma1=bad)
        assert str(caught.value) == (f"gamma1={bad!r} is invalid: expected a number or a "
                                     f"sequence of numbers")
    assert FrictionParameters(gamma1=("0.5",) * 3).gamma1 == (0.5,) * 3  # numbers as text


def test_friction_from_a_dictionary_names_what_is_wrong():
    good = FrictionParameters().as_dict()
    with pytest.raises(ParameterError) as caught:
        FrictionParameters.from_dict({**good, "gamma7": [1.0], "mu": [0.1]})
    assert str(caught.value) == ("friction=['gamma7', 'mu'] is invalid: expected only the keys "
                                 "gamma1..gamma6")
    partial = {k: v for k, v in good.items() if k not in ("gamma2", "gamma5")}
    with pytest.raises(ParameterError) as caught:
        FrictionParameters.from_dict(partial)
    assert str(caught.value) == ("friction=['gamma2', 'gamma5'] is invalid: expected all of "
                                 "gamma1..gamma6")
    assert FrictionParameters.from_dict({k: list(v) for k, v in good.items()}) == \
        FrictionParameters()


def test_a_stribeck_level_of_exactly_one_still_counts():
    """g1 (tanh(g2 w) - tanh(g3 w)) + g4 tanh(g5 w) + g6 w with g1 = 1, g2 = 5, g3 = 20,
    g4 = 0.5, g5 = 50, g6 = 0.1 at w = 0.1 rad/s: tanh(0.5) - tanh(2) + 0.5 tanh(5) + 0.01."""
    f = FrictionParameters(gamma1=(1.0,), gamma2=(5.0,), gamma3=(20.0,), gamma4=(0.5,),
                           gamma5=(50.0,), gamma6=(0.1,))
    expected = math.tanh(0.5) - math.tanh(2.0) + 0.5 * math.tanh(5.0) + 0.01
    assert f.torque([0.1])[0] == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("drop, add", [("gamma1", None), (None, "gamma0")])
def test_friction_from_a_dictionary_takes_exactly_gamma1_to_gamma6(drop, add):
    data = {k: v for k, v in FrictionParameters().as_dict().items() if k != drop}
    if add:
        data[add] = [1.0, 1.0, 1.0]
    with pytest.raises(ParameterError, match=r"^friction=\['gamma[01]'\] is invalid"):
        FrictionParameters.from_dict(data)


def test_uniform_friction_gives_every_joint_the_same_law():
    f = FrictionParameters.uniform(4, coulomb=0.3, coulomb_rate=50.0, viscous=0.1)
    assert f.n_joints == 4
    assert f.gamma4 == (0.3,) * 4 and f.gamma5 == (50.0,) * 4 and f.gamma6 == (0.1,) * 4
    assert f.gamma1 == f.gamma2 == f.gamma3 == (0.0,) * 4  # no Stribeck term
    np.testing.assert_allclose(f.torque(np.full(4, 0.02)), 0.3 * math.tanh(1.0) + 0.002,
                               rtol=1e-15)


@pytest.mark.parametrize(("window", "order", "field", "expected"), [
    (2, 2, "window", "an odd number of samples >= 3"),   # too short
    (1, 2, "window", "an odd number of samples >= 3"),   # odd but too short
    (4, 2, "window", "an odd number of samples >= 3"),   # even
    (9.0, 2, "window", "an odd number of samples >= 3"),  # not an int
    (7, 1, "order", "a degree from 2 to window - 1"),    # a line cannot give theta_ddot
    (7, 7, "order", "a degree from 2 to window - 1"),    # as many terms as samples
    (7, 2.0, "order", "a degree from 2 to window - 1"),
])
def test_the_differentiator_refuses_windows_and_orders_by_name(window, order, field,
                                                                expected):
    from delta_pin.analysis.differentiation import SavitzkyGolay

    bad = window if field == "window" else order
    with pytest.raises(ParameterError, match=rf"^{field}={bad!r} is invalid: expected "
                                             rf"{expected}"):
        SavitzkyGolay(window=window, order=order)


def test_the_differentiators_boundaries_are_accepted():
    from delta_pin.analysis.differentiation import SavitzkyGolay

    assert SavitzkyGolay(window=3, order=2).window == 3  # the shortest window
    assert SavitzkyGolay(window=5, order=4).order == 4  # the highest order it allows


@pytest.mark.parametrize(("field", "bad", "expected"), [
    ("after", -1e-9, r"a time >= 0 \[s\]"), ("after", math.nan, r"a time >= 0 \[s\]"),
    ("after", math.inf, r"a time >= 0 \[s\]"),
    ("rho_assumed", 0.0, "a positive number"), ("rho_assumed", math.inf, "a positive number"),
    ("lambda1", -1.0, "a positive number"), ("lambda1", math.nan, "a positive number"),
    ("lambda2", 0.0, "a positive number"),
    ("time_unit", "fortnights", r"one of \['ms', 'ns', 's', 'us'\]"),
])
def test_the_validator_settings_refuse_bad_values_by_name(field, bad, expected):
    from delta_pin.analysis.validation import ValidationSettings

    with pytest.raises(ParameterError, match=rf"^{field}={bad!r} is invalid: expected "
                                             rf"{expected}"):
        ValidationSettings(**{field: bad})
    ok = {"after": 0.0, "rho_assumed": 1e-9, "lambda1": 1e-9, "lambda2": 1e-9,
          "time_unit": "ms"}[field]
    assert getattr(ValidationSettings(**{field: ok}), field) == ok  # the boundary passes
