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


def test_computed_torque_with_the_exact_model_gives_the_pd_poles():
    """Exact model, no friction, no noise: the error obeys I e'' + kd e' + kp e = 0 with the
    known I. For kp = 25 N m/rad, kd = 1 N m s/rad and I = 4.0258e-3 kg m^2 its roots are
    s = -124.2 +- 96.0, so after the fast mode (-220.2 /s) has died out a small step's error
    decays at 28.2 /s. Sampled at 1 ms, with the derivative a near backward difference
    (N T = 10) that lags by about a period, the measured rate is within 8 % of the
    continuous one (5 % for this I, 5.1 % for twice it); the known I given explicitly is
    the one used (twice I: 34.7 /s, where ignoring it gives 28.2)."""
    from delta_pin import DeltaModel, FrictionParameters
    from delta_pin.controllers.computed_torque import ComputedTorqueController
    from delta_pin.simulation.simulator import SimulationSettings, simulate
    from delta_pin.trajectories import JointReference

    model = DeltaModel.from_parameters()
    inertia = float(model.known_inertia[0, 0])
    kp, kd = 25.0, 1.0
    roots = np.roots([inertia, kd, kp])
    slow = -max(roots.real)
    assert slow == pytest.approx(28.2, abs=0.05)
    settings = SimulationSettings(duration=0.25, noise_variance=0.0,
                                  initial_theta=(0.1, -0.05, 0.2))
    t = settings.times()
    goal = np.array([0.11, -0.04, 0.21])
    still = np.tile(goal, (len(t), 1))
    zero = np.zeros_like(still)
    reference = JointReference(t, zero, zero, zero, still, zero, zero)
    for known in (None, 2 * inertia):
        controller = ComputedTorqueController(model, None, PDGains(kp=kp, kd=kd, n=1e4),
                                              known_inertia=known)
        run = simulate(model, controller, reference, settings, FrictionParameters.none())
        error = np.abs(goal - run.theta)[:, 0]
        window = (t > 0.06) & (t < 0.2)
        rate = -np.polyfit(t[window], np.log(error[window]), 1)[0]
        i = inertia if known is None else known
        expected = -max(np.roots([i, kd, kp]).real)
        assert rate == pytest.approx(expected, rel=0.08), (known, rate, expected)
