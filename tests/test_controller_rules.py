"""The controllers' building blocks against values worked out by hand."""

import math

import numpy as np
import pytest

from delta_pin import ParameterError
from delta_pin.controllers import CompensatedPD, VirtualSensorController
from delta_pin.controllers.base import DirtyDerivative
from delta_pin.controllers.pd import PDGains
from delta_pin.observers import Estimator
from delta_pin.observers.adaptive_gain import AdaptiveGain
from delta_pin.observers.super_twisting import ObserverGains, SuperTwistingObserver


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
    assert filt.value is None  # no estimate before the first sample
    out = [filt.update(np.array([k * period])) for k in range(2000)]
    assert out[0].shape == (1,) and out[0][0] == 0.0  # no kick on the first sample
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
    from delta_pin.simulation.settings import SimulationSettings
    from delta_pin.simulation.simulator import simulate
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


class _Known(Estimator):
    """An estimator that returns a fixed zeta_hat and records what it is told."""

    name = "known"

    def __init__(self, zeta_hat):
        super().__init__(np.array([1e-3, 2e-3, 3e-3]))
        self.zeta_hat = np.asarray(zeta_hat, dtype=float)
        self.x1_hat = np.array([0.1, 0.2, 0.3])
        self.propagated = []

    def reset(self, sample_period):
        self.start(sample_period)
        self.propagated = []

    def estimate(self, theta):
        return self.zeta_hat.copy()

    def propagate(self, tau):
        self.propagated.append((tau.copy(), self.sample_period))
        self.x1_hat = self.x1_hat + 1.0  # moves, so the telemetry must be taken before


@pytest.mark.parametrize("sign, factor", [("corrected", -1.0), ("as_printed", 1.0)])
def test_the_compensated_pd_subtracts_k_times_zeta_hat(sign, factor):
    """tau = tau_PD - k zeta_hat (the sign corrected; + as printed), k of Eq. (18) at
    e = theta - theta_d: with kt = 0.2 and e_max = 1 rad, errors of 0.25, -0.5 and 2 rad give
    k = 0.8, 0.6 and 0.2. The PD part is what the same controller gives with no estimate."""
    from delta_pin.controllers.compensated import CompensatedPD
    from delta_pin.observers.adaptive_gain import AdaptiveGain

    theta, theta_d = np.array([0.25, -0.5, 1.0]), np.array([0.0, 0.0, -1.0])
    gains = PDGains(kp=(10.0, 20.0, 30.0), kd=(1.0, 2.0, 3.0))
    adaptive = AdaptiveGain(kt=0.2, e_max=1.0)

    def first_torque(zeta_hat):
        ctl = CompensatedPD(_Known(zeta_hat), gains, adaptive, sign, name="c")
        ctl.reset(1e-3)
        return ctl, ctl.update(0.0, theta, theta_d, np.zeros(3), np.zeros(3))

    _, pd_only = first_torque(np.zeros(3))
    np.testing.assert_allclose(pd_only, [-2.5, 10.0, -60.0], rtol=1e-15)  # kp (θd - θ)
    ctl, tau = first_torque([1.0, -2.0, 4.0])
    np.testing.assert_allclose(tau - pd_only, factor * np.array([0.8, 0.6, 0.2])
                               * [1.0, -2.0, 4.0], rtol=1e-14)
    # The estimator was advanced with the torque applied, at the controller's period, and
    # the telemetry holds its state from before that step.
    (told, period), = ctl.estimator.propagated
    assert np.array_equal(told, tau) and period == 1e-3
    np.testing.assert_allclose(ctl.telemetry["x1_hat"], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(ctl.telemetry["gain"], [0.8, 0.6, 0.2])
    assert ctl.describe()["estimator"]["name"] == "known"
    assert ctl.describe()["known_inertia_kg_m2"] == [1e-3, 2e-3, 3e-3]
    assert ctl.describe()["compensation_sign"] == sign
    with pytest.raises(ParameterError, match=r"^compensation_sign='minus' is invalid: "
                                             r"expected one of \('corrected', 'as_printed'\)"):
        CompensatedPD(_Known(np.zeros(3)), compensation_sign="minus")
    assert CompensatedPD(_Known(np.zeros(3))).name == "pd_known"

    class Unnamed(_Known):  # an estimator with no name of its own
        name = Estimator.name

    anonymous = CompensatedPD(Unnamed(np.zeros(3)))
    assert anonymous.name == "pd_estimator"
    assert anonymous.describe()["estimator"]["name"] == "estimator"

    class DuckTyped:  # the methods without the contract: refused in one line
        def reset(self):
            pass

        def estimate(self, theta):
            return np.zeros(3)

    with pytest.raises(ParameterError, match=r"^estimator='DuckTyped' is invalid: expected a "
                                             r"delta_pin.observers.Estimator .*; it lacks "
                                             r"propagate$"):
        CompensatedPD(DuckTyped())


def test_the_virtual_sensor_uses_the_gains_it_is_given():
    from delta_pin.controllers.virtual_sensor import VirtualSensorController
    from delta_pin.observers import ObserverGains
    from delta_pin.observers.adaptive_gain import AdaptiveGain

    ctl = VirtualSensorController(np.full(3, 4e-3), PDGains(kp=7.0, kd=0.5),
                                  ObserverGains(lambda1=30.0, lambda2=900.0),
                                  AdaptiveGain(kt=0.4), "as_printed")
    record = ctl.describe()
    assert record["name"] == ctl.name == "virtual_sensor"
    assert record["pd"]["kp"] == 7.0 and record["adaptive_gain"]["kt"] == 0.4
    assert record["observer"]["lambda1"] == 30.0 and record["compensation_sign"] == "as_printed"


def test_computed_torque_records_the_model_it_uses(tmp_path):
    from delta_pin import DeltaModel, DeltaParameters, FrictionParameters
    from delta_pin.controllers.computed_torque import ComputedTorqueController
    from delta_pin.robot.urdf_writer import urdf_text

    generated = ComputedTorqueController(DeltaModel.from_parameters(
        DeltaParameters(platform_mass=0.3)), FrictionParameters())
    record = generated.describe()
    assert record["model"]["parameters"]["platform_mass"] == 0.3
    assert record["friction"]["gamma4"] == [0.6, 0.5, 0.4]
    path = tmp_path / "delta.urdf"
    path.write_text(urdf_text())
    from_file = ComputedTorqueController(DeltaModel.from_urdf(path)).describe()
    assert from_file["model"]["parameters"] is None and from_file["friction"] is None
    assert from_file["model"]["source"] == str(path)


@pytest.mark.parametrize("kwargs, message", [
    ({"kp": -1.0}, "kp=-1.0 is invalid: expected non-negative finite gains"),
    ({"n": (1.0, 2.0, 3.0)}, "n=(1.0, 2.0, 3.0) is invalid: expected one filter bandwidth "
                             "for every joint"),
    ({"discretisation": "zoh"}, "discretisation='zoh' is invalid: expected one of "
                                "('backward_euler', 'forward_euler', 'tustin')"),
])
def test_pd_gains_name_the_bad_value(kwargs, message):
    with pytest.raises(ParameterError) as caught:
        PDGains(**kwargs)
    assert str(caught.value) == message


def test_the_filtered_derivative_names_its_limits():
    """Forward Euler's pole 1 - N T leaves the unit circle at N T = 2: refused there."""
    with pytest.raises(ParameterError) as caught:
        DirtyDerivative(2000.0, 1e-3, "forward_euler")
    assert str(caught.value) == ("n=2000.0 is invalid: expected N T < 2 for forward_euler "
                                 "(got N T = 2)")
    assert DirtyDerivative(1999.0, 1e-3, "forward_euler")._a == pytest.approx(-0.999)
    with pytest.raises(ParameterError) as caught:
        DirtyDerivative(100.0, 1e-3, "zoh")
    assert str(caught.value) == ("discretisation='zoh' is invalid: expected one of "
                                 "('backward_euler', 'forward_euler', 'tustin')")
    assert PDGains.for_poles(np.ones(3), 10.0, 1.0).n == PDGains().n  # the PD's own filter


@pytest.mark.parametrize("kwargs", [
    {},
    {"observer": "standard"},
    {"adaptive": AdaptiveGain(enabled=False), "compensation_sign": "as_printed"},
    {"pd": PDGains(kp=(20.0, 25.0, 30.0), kd=(0.5, 1.0, 1.5), n=300.0,
                   discretisation="tustin"), "adaptive": AdaptiveGain(kt=0.4, e_max=0.3)},
])
def test_the_virtual_sensors_joint_by_joint_update_is_the_generic_one_to_the_bit(kwargs):
    """VirtualSensorController computes CompensatedPD's update on the super-twisting
    observer in Python floats; the same operations in the same order give the same bits.
    Measured angles that wander, cross the estimate and sit on it exactly (x1~ = 0, where
    sign(0) = 0) exercise every branch."""
    inertia = np.array([4.0e-3, 5.0e-3, 3.0e-3])
    kwargs = dict(kwargs)
    observer = ObserverGains(z2_form=kwargs.pop("observer", "as_printed"), x1_hat0=0.05)
    fast = VirtualSensorController(inertia, observer=observer, **kwargs)
    generic = CompensatedPD(SuperTwistingObserver(inertia, observer), kwargs.get("pd"),
                            kwargs.get("adaptive"), kwargs.get("compensation_sign",
                                                               "corrected"))
    rng = np.random.default_rng(7)
    for ctl in (fast, generic):
        ctl.reset(1e-3)
    for k in range(400):
        theta = 0.1 * np.sin(0.02 * k + np.arange(3)) + 1e-3 * rng.standard_normal(3)
        if k == 200:
            theta = generic.estimator.x1_hat  # on the estimate exactly
        theta_d = 0.1 * np.sin(0.02 * k + 0.1 + np.arange(3))
        taus = [ctl.update(1e-3 * k, theta, theta_d, np.zeros(3), np.zeros(3))
                for ctl in (fast, generic)]
        assert np.array_equal(taus[0], taus[1]), k
        for key in ("zeta_hat", "gain", "x1_hat", "x2_hat"):
            assert np.array_equal(fast.telemetry[key], generic.telemetry[key]), (k, key)
    for attr in ("x1_hat", "x2_hat", "z1", "z2"):
        assert np.array_equal(getattr(fast.estimator, attr), getattr(generic.estimator, attr))
