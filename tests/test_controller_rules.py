"""The controllers' building blocks against values worked out by hand."""

import math

import numpy as np
import pytest

from delta_pin import ParameterError
from delta_pin.controllers.base import DirtyDerivative, PDGains


@pytest.mark.parametrize("inertia", [np.array([2.0, 4.0, 0.5]),
                                     np.diag([2.0, 4.0, 0.5])])
def test_pd_gains_for_poles_place_the_roots(inertia):
    """I s^2 + kd s + kp has its roots at |s| = w with damping ratio zeta = -Re s / |s|
    (w = 30 rad/s, zeta = 0.6: s = -18 +- 24 j)."""
    gains = PDGains.for_poles(inertia, 30.0, 0.6, n=250.0)
    assert gains.n == 250.0
    diag = np.diag(inertia) if inertia.ndim == 2 else inertia
    for i, moment in enumerate(diag):
        roots = np.roots([moment, gains.kd[i], gains.kp[i]])
        np.testing.assert_allclose(sorted(roots, key=lambda r: r.imag), [-18 - 24j, -18 + 24j],
                                   rtol=1e-12)


@pytest.mark.parametrize("field, value", [("kp", -1.0), ("kd", math.nan), ("n", math.inf),
                                          ("kp", (1.0, -2.0, 3.0))])
def test_pd_gains_refuse_negative_or_non_finite_values(field, value):
    with pytest.raises(ParameterError, match=f"^{field}="):
        PDGains(**{field: value})
    assert PDGains(**{field: 0.0}).__getattribute__(field) == 0.0  # zero is allowed


@pytest.mark.parametrize("form, pole", [
    ("backward_euler", lambda nt: 1 / (1 + nt)),
    ("forward_euler", lambda nt: 1 - nt),
    ("tustin", lambda nt: (2 - nt) / (2 + nt)),
])
def test_the_filtered_derivative_has_the_poles_of_its_discretisation(form, pole):
    """N s / (s + N) with s mapped by the discretisation: its pole z_p and a unit ramp's
    steady derivative (exactly 1 for each form, since the filter has unit gain on
    d/dt at low frequency)."""
    n, period = 100.0, 1e-3
    filt = DirtyDerivative(n, period, form)
    assert filt._a == pytest.approx(pole(n * period), rel=1e-14)
    out = [filt.update(np.array([k * period])) for k in range(2000)]
    assert out[0][0] == 0.0  # no kick on the first sample
    assert out[-1][0] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ParameterError, match="N T < 2 for forward_euler"):
        DirtyDerivative(2500.0, period, "forward_euler")
