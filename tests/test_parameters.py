import math

import numpy as np
import pytest

from delta_pin import DeltaParameters, FrictionParameters, ParameterError

INERTIA_REL = 1e-15


def test_known_inertia_matches_hand_computation(params):
    # Section 2: I = km^2 Im + La^2 (ma/3 + me + 2/3 mb) with Table II values.
    expected = 0.01**2 * 81.6e-3 + 0.18**2 * (0.190 / 3 + 0.024 + 2 / 3 * 0.055)
    assert params.known_inertia == pytest.approx(expected, rel=INERTIA_REL)
    assert params.known_inertia == pytest.approx(4.0258e-3, abs=1e-7)
    np.testing.assert_array_equal(params.known_inertia_matrix, expected * np.eye(3))


def test_other_reading_of_motor_inertia_is_a_parameter(params):
    # docs/reading-the-paper.md: Im without km^2 gives 0.0856 kg m^2.
    assert params.replace(gear_ratio=1.0).known_inertia == pytest.approx(0.0856, abs=1e-4)


@pytest.mark.parametrize("name", ["upper_arm_length", "lower_arm_length", "base_radius",
                                  "platform_radius", "upper_arm_mass", "platform_mass"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_non_positive_values_are_refused_by_name(params, name, bad):
    with pytest.raises(ParameterError, match=name):
        params.replace(**{name: bad})


def test_geometry_that_cannot_assemble_is_refused():
    with pytest.raises(ParameterError, match="lower_arm_length.*assembles"):
        DeltaParameters(lower_arm_length=0.2)


def test_parameters_are_frozen(params):
    with pytest.raises(AttributeError):
        params.upper_arm_length = 1.0  # type: ignore[misc]


def test_scaled_masses(params):
    heavy = params.scaled_masses(1.3)
    assert heavy.platform_mass == pytest.approx(1.3 * params.platform_mass)
    assert heavy.upper_arm_length == params.upper_arm_length


def test_friction_matches_the_printed_law(rng):
    fr = FrictionParameters()
    w = rng.normal(0, 2, 3)
    g = [np.array(getattr(fr, f"gamma{k}")) for k in range(1, 7)]
    expected = g[0] * (np.tanh(g[1] * w) - np.tanh(g[2] * w)) + g[3] * np.tanh(g[4] * w) + g[5] * w
    np.testing.assert_allclose(fr.torque(w), expected, rtol=1e-15)
    # Table I has gamma2 = gamma3: the Stribeck term vanishes (docs/reading-the-paper.md).
    np.testing.assert_allclose(fr.torque(w), g[3] * np.tanh(g[4] * w) + g[5] * w, rtol=1e-15)
    # Skipping the vanishing term changes nothing, to the bit; a live one is evaluated.
    np.testing.assert_array_equal(fr.torque(w), expected)
    live = fr.replace(gamma3=(5.0, 10.0, 10.0))
    g2 = [np.array(getattr(live, f"gamma{k}")) for k in range(1, 7)]
    np.testing.assert_array_equal(live.torque(w), g2[0] * (np.tanh(g2[1] * w) - np.tanh(
        g2[2] * w)) + g2[3] * np.tanh(g2[4] * w) + g2[5] * w)
    slow = np.array([0.05, -0.02, 0.1])  # where tanh(5 w) and tanh(10 w) differ
    assert abs(live.torque(slow)[0] - fr.torque(slow)[0]) > 0.1


def test_friction_opposes_motion_and_none_is_zero(rng):
    fr = FrictionParameters()
    w = rng.normal(0, 2, 3)
    assert np.all(np.sign(fr.torque(w)) == np.sign(w))
    np.testing.assert_array_equal(FrictionParameters.none().torque(w), np.zeros(3))
    np.testing.assert_allclose(fr.scaled(2.0).torque(w), 2 * fr.torque(w), rtol=1e-15)


def test_friction_refuses_negative_coefficients():
    with pytest.raises(ParameterError, match=r"gamma4\[1\]"):
        FrictionParameters(gamma4=(0.6, -0.5, 0.4))
