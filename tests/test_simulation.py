import dataclasses
import math

import numpy as np
import pytest

from delta_pin import FrictionParameters, SimulationError, TrajectoryError
from delta_pin.analysis.metrics import compute_metrics
from delta_pin.controllers import (
    ComputedTorqueController,
    DirtyDerivative,
    PDController,
    VirtualSensorController,
)
from delta_pin.observers import AdaptiveGain, ObserverGains
from delta_pin.simulation.plant import ClosedChainPlant
from delta_pin.simulation.result import SimulationResult
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate
from delta_pin.trajectories import Circle, joint_reference

STEP_HALVING_RAD = 1e-6  # PD run: theta at the end, plant step halved
ENERGY_REL = 1e-6  # frictionless swing over 1 s
CLOSURE_M = 1e-10  # closure residual (before each projection, for the RK4 scheme)
BACKENDS_AGREE_RAD = 1e-12  # compiled kernel against the Python plant over a run
SHORT = SimulationSettings(duration=0.3)


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["multirate", "rk4"])
@pytest.mark.parametrize("noise", [1e-3, 0.0])
def test_step_halving_converges(distributed, noise, scheme):
    """The 5 s default run with PD only: halving the plant step moves theta(5 s) < 1e-6 rad."""
    base = SimulationSettings(duration=5.0, noise_variance=noise, scheme=scheme)
    ref = joint_reference(Circle(), distributed.geometry, base.times())
    a = simulate(distributed, PDController(), ref, base)
    assert a.config["integration"]["scheme"] == scheme
    halved = dataclasses.replace(base, substeps=2 * base.integration()["substeps"])
    b = simulate(distributed, PDController(), ref, halved)  # the fine steps halve too
    assert np.max(np.abs(a.theta[-1] - b.theta[-1])) < STEP_HALVING_RAD
    assert np.max(a.closure_residual) < CLOSURE_M


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["multirate", "rk4"])
def test_coarse_step_without_refinement_does_not_converge_with_noise(distributed, scheme):
    """Why the refinement exists: without it the noisy run is off by more than 1e-6 rad."""
    base = SimulationSettings(duration=2.0, friction_refine=1, scheme=scheme)
    ref = joint_reference(Circle(), distributed.geometry, base.times())
    base = dataclasses.replace(base, substeps=2)
    a = simulate(distributed, PDController(), ref, base)
    b = simulate(distributed, PDController(), ref, dataclasses.replace(base, substeps=4))
    assert a.config["integration"]["friction_refine"] == 1
    assert np.max(np.abs(a.theta[-1] - b.theta[-1])) > 10 * STEP_HALVING_RAD


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["multirate", "rk4"])
def test_frictionless_swing_under_gravity_keeps_its_energy(distributed, scheme):
    """Swing about the pose held by a constant torque: E = T + U - tau0 . theta is conserved.

    Fully unforced, the arms fall out of the workspace within the second; a constant
    torque is a potential of its own, so the test stays a conservation law.
    """
    import pinocchio as pin

    plant = ClosedChainPlant(distributed, FrictionParameters.none())
    tau0 = distributed.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3))
    state = distributed.full_state(np.array([0.3, -0.2, 0.1]))
    q, v = state.q, state.v
    act = distributed.idx_act

    def energy(q, v):
        return (pin.computeKineticEnergy(distributed.model, distributed.data, q, v)
                + pin.computePotentialEnergy(distributed.model, distributed.data, q)
                - tau0 @ q[act])

    e0 = energy(q, v)
    swing = 0.0
    for _ in range(1000):  # 1 s at 1 ms: four RK4 steps, or one multirate interval
        out = (plant.advance(q, v, tau0, 1e-3, 4) if scheme == "rk4"
               else plant.advance_multirate(q, v, tau0, 1e-3))
        q, v = out.q, out.v
        swing = max(swing, pin.computeKineticEnergy(distributed.model, distributed.data, q, v))
    assert swing > 1e-3  # it really swung
    assert abs(energy(q, v) - e0) / abs(e0) < ENERGY_REL


def test_true_zeta_is_inertia_times_acceleration_minus_torque(distributed):
    r = simulate(distributed, PDController(), settings=SHORT)
    inertia = np.diag(distributed.known_inertia)
    np.testing.assert_allclose(r.zeta, inertia * r.theta_ddot - r.tau, rtol=0, atol=1e-15)
    # Independent: Eq. (4) with errata, zeta = -(M~ theta_ddot + C theta_dot + G + tau_F).
    k = 137
    m, c, g = distributed.dynamics(r.theta[k], r.theta_dot[k])
    m_tilde = m - distributed.known_inertia
    expected = -(m_tilde @ r.theta_ddot[k] + c + g + r.friction[k])
    np.testing.assert_allclose(r.zeta[k], expected, rtol=1e-9, atol=1e-12)


def test_same_seed_same_result_bit_for_bit(distributed):
    vs = lambda: VirtualSensorController(distributed.known_inertia)  # noqa: E731
    a = simulate(distributed, vs(), settings=SHORT)
    b = simulate(distributed, vs(), settings=SHORT)
    assert a.equals(b)
    c = simulate(distributed, vs(), settings=dataclasses.replace(SHORT, seed=1))
    assert not a.equals(c)


def test_result_round_trips_through_files(distributed, tmp_path):
    r = simulate(distributed, VirtualSensorController(distributed.known_inertia), settings=SHORT)
    r.save(tmp_path / "run")
    back = SimulationResult.load(tmp_path / "run")
    assert back.equals(r)
    assert back.config["settings"]["seed"] == 0
    assert "pin" in back.config["versions"]


def test_controller_sees_only_measured_angles(distributed):
    seen = []

    class Spy(PDController):
        def update(self, t, theta, *ref):
            seen.append(theta.copy())
            return super().update(t, theta, *ref)

    r = simulate(distributed, Spy(), settings=SHORT)
    np.testing.assert_array_equal(np.array(seen), r.theta_measured)
    assert np.std(r.theta_measured - r.theta) == pytest.approx(np.sqrt(1e-3), rel=0.1)


def test_computed_torque_with_exact_model_beats_pd_without_noise(distributed):
    quiet = SimulationSettings(duration=1.5, noise_variance=0.0)
    ref = joint_reference(Circle(), distributed.geometry, quiet.times())
    pd = compute_metrics(simulate(distributed, PDController(), ref, quiet))
    ct = compute_metrics(simulate(distributed, ComputedTorqueController(
        distributed, FrictionParameters()), ref, quiet))
    assert ct.ee_error_rms_last_second_mm < 0.2 * pd.ee_error_rms_last_second_mm


@pytest.mark.slow
def test_unstable_run_stops_with_partial_result(distributed):
    class Shove(PDController):  # drives arm 1 up until it leaves the workspace
        def update(self, t, theta, *ref):
            return np.array([-3.0, 0.0, 0.0])

    with pytest.raises(SimulationError, match="left the workspace") as info:
        simulate(distributed, Shove(), settings=SimulationSettings(duration=3.0))
    partial = info.value.partial
    assert partial is not None and 0 < partial.n < 3000
    assert np.all(np.isfinite(partial.theta))
    assert partial.error == str(info.value)


def test_reference_leaving_workspace_is_refused_with_time(distributed):
    with pytest.raises(TrajectoryError, match=r"t=0\.[1-9]\d* s"):
        simulate(distributed, PDController(), Circle(radius=0.3, centre=(-0.3, 0.0, -0.37)),
                 SimulationSettings(duration=1.0))


def test_observer_standard_form_switches(distributed):
    obs = VirtualSensorController(distributed.known_inertia,
                                  observer=ObserverGains(z2_form="standard"))
    r = simulate(distributed, obs, settings=dataclasses.replace(SHORT, noise_variance=0.0))
    inertia = distributed.known_inertia[0, 0]
    np.testing.assert_allclose(np.abs(r.zeta_hat), 5000 * inertia, rtol=1e-12)


def test_adaptive_gain_eq18():
    k = AdaptiveGain(kt=0.1, e_max=1.0)
    np.testing.assert_allclose(k(np.array([0.0, 0.5, 2.0])), [1.0, 0.55, 0.1])
    np.testing.assert_array_equal(AdaptiveGain(enabled=False)(np.ones(3)), np.ones(3))


@pytest.mark.parametrize("method", ["backward_euler", "forward_euler", "tustin"])
def test_dirty_derivative_of_a_ramp(method):
    d = DirtyDerivative(100.0, 1e-3, method)
    for k in range(2000):
        out = d.update(np.full(3, 0.7 * k * 1e-3))
    np.testing.assert_allclose(out, 0.7, rtol=1e-9)


def test_settings_refuse_bad_values():
    from delta_pin import ParameterError

    with pytest.raises(ParameterError, match="noise_variance"):
        SimulationSettings(noise_variance=-1)
    with pytest.raises(ParameterError, match="substeps"):
        SimulationSettings(substeps=0)


def _require_kernel():
    import os

    from delta_pin.kernel import kernel_status

    if os.environ.get("DELTA_PIN_NO_NATIVE"):
        pytest.skip("compiled kernel disabled by DELTA_PIN_NO_NATIVE")
    assert kernel_status() == "available", kernel_status()


def test_native_kernel_matches_python_plant(distributed):
    _require_kernel()
    from delta_pin.simulation.native import NativePlant

    plant_py, plant_c = ClosedChainPlant(distributed), NativePlant(distributed)
    state = distributed.full_state(np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.3, 0.2]))
    tau = np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(plant_c.acceleration(state.q, state.v, tau),
                               plant_py.acceleration(state.q, state.v, tau), rtol=0, atol=1e-13)
    a = plant_py.advance(state.q, state.v, tau, 1e-3, 4, 4)
    b = plant_c.advance(state.q, state.v, tau, 1e-3, 4, 4)
    for x, y in ((a.q, b.q), (a.v, b.v), (a.a_start, b.a_start), (a.platform, b.platform)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-13)
    assert 0 < b.rcond <= 1


@pytest.mark.slow
def test_backends_agree_over_a_run(distributed):
    _require_kernel()
    settings = SimulationSettings(duration=0.5)
    a = simulate(distributed, VirtualSensorController(distributed.known_inertia), None,
                 dataclasses.replace(settings, backend="native"))
    b = simulate(distributed, VirtualSensorController(distributed.known_inertia), None,
                 dataclasses.replace(settings, backend="python"))
    assert (a.config["plant_backend"], b.config["plant_backend"]) == ("native", "python")
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=BACKENDS_AGREE_RAD)
    np.testing.assert_allclose(a.zeta, b.zeta, rtol=0, atol=1e-9)


def test_convergence_time_needs_a_settled_tail(distributed):
    r = simulate(distributed, VirtualSensorController(distributed.known_inertia),
                 settings=dataclasses.replace(SHORT, noise_variance=0.0))
    r.x1_hat[:] = r.theta
    r.x1_hat[-2] += 1.0  # leaves the band just before the end
    met = compute_metrics(r)
    assert met.observer_convergence_time is None and met.zeta_error_rms is None
    r.x1_hat[-2] = r.theta[-2]
    assert compute_metrics(r).observer_convergence_time == 0.0


def test_pd_gains_refuse_bad_values_by_name():
    from delta_pin import ParameterError
    from delta_pin.controllers import PDGains

    with pytest.raises(ParameterError, match="discretisation"):
        PDGains(discretisation="zoh")
    with pytest.raises(ParameterError, match="kp"):
        PDGains(kp=(1.0, -2.0, 3.0))
    g = PDGains.for_poles(np.array([2.0, 4.0]), 10.0, 0.5)
    np.testing.assert_allclose(g.kp, [200.0, 400.0])
    np.testing.assert_allclose(g.kd, [20.0, 40.0])


#: The Stribeck torque recovered from the plants' accelerations, against Section 6's law.
STRIBECK_RECOVERY_NM = 1e-9


@pytest.mark.parametrize("backend", ["python", "native"])
def test_the_plants_apply_the_stribeck_term_of_section_6(distributed, backend):
    """Table I makes the Stribeck term vanish (gamma2 = gamma3); with gamma3 = 30 it lives.

    The friction torque is read off each plant's own accelerations, tau_F = -K^-1 (a_A - a_B)
    with K the plant's response to unit torques, and compared with the paper's law
    gamma1 (tanh(gamma2 w) - tanh(gamma3 w)) written here from Section 6.
    """
    from delta_pin import FrictionParameters
    from delta_pin.simulation.plants import make_plant

    if backend == "native":
        from delta_pin.kernel import kernel_status

        if kernel_status() != "available":
            pytest.skip(f"compiled kernel {kernel_status()}")
    g1, g2, g3 = np.array([0.7, 0.6, 5.0]), 10.0, 30.0
    live = FrictionParameters().replace(gamma1=tuple(g1), gamma3=(g3, g3, g3))
    dead = live.replace(gamma1=(0.0, 0.0, 0.0))
    w = np.array([0.05, -0.08, 0.12])  # rad/s, where tanh(10 w) - tanh(30 w) is large
    state = distributed.full_state(np.array([0.2, -0.1, 0.3]), w)
    act = distributed.idx_act
    plant_live, used = make_plant(distributed, live, backend)
    plant_dead, _ = make_plant(distributed, dead, backend)
    assert used == backend
    tau = np.array([0.4, -0.3, 0.2])
    a_live = plant_live.acceleration(state.q, state.v, tau)[act]
    a_dead = plant_dead.acceleration(state.q, state.v, tau)[act]
    k = np.column_stack([plant_dead.acceleration(state.q, state.v, tau + e)[act] - a_dead
                         for e in np.eye(3)])
    recovered = -np.linalg.solve(k, a_live - a_dead)
    expected = g1 * (np.tanh(g2 * w) - np.tanh(g3 * w))  # Section 6, the Stribeck term
    assert np.max(np.abs(expected)) > 0.1  # the term is live here
    np.testing.assert_allclose(recovered, expected, rtol=0, atol=STRIBECK_RECOVERY_NM)


#: After every period the state is on the closures to round-off (the multirate assembly
#: stops at 1e-14 m; one Newton step of the rk4 projection reaches 2e-16 m), and its
#: velocity is in the closures' tangent space (|J v| measured at 1.5e-15 m/s).
CLOSURE_AFTER_PERIOD_M = 1e-13
TANGENT_VELOCITY_M_S = 1e-13
#: The rk4 scheme's drift over one period, before its projection.
DRIFT_BEFORE_PROJECTION_M = 1e-10


class _Checked:
    """A plant that measures, after every period, the closure residual and J v."""

    def __init__(self, plant, model):
        self.plant, self.model = plant, model
        self.after, self.tangent, self.before = [], [], []

    def _check(self, out):
        jac = self.model._closure_jacobian(out.q)
        self.after.append(float(np.linalg.norm(self.model._residual_from_data())))
        self.tangent.append(float(np.linalg.norm(jac @ out.v)))
        self.before.append(out.residual_before)
        return out

    def advance(self, *args, **kwargs):
        return self._check(self.plant.advance(*args, **kwargs))


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["python", "native"])
@pytest.mark.parametrize("scheme", ["rk4", "multirate"])
def test_every_period_ends_on_the_closures_with_a_tangent_velocity(distributed, backend,
                                                                   scheme):
    from delta_pin.simulation.plants import make_plant

    if backend == "native":
        from delta_pin.kernel import kernel_status

        if kernel_status() != "available":
            pytest.skip(f"compiled kernel {kernel_status()}")
    plant, _ = make_plant(distributed, FrictionParameters(), backend)
    checked = _Checked(plant, distributed)
    if scheme == "multirate":
        checked.advance_multirate = lambda *a, **k: checked._check(
            plant.advance_multirate(*a, **k))
    simulate(distributed, VirtualSensorController(distributed.known_inertia),
             settings=SimulationSettings(duration=1.0, scheme=scheme), plant=checked)
    assert len(checked.after) == 1000
    assert max(checked.after) < CLOSURE_AFTER_PERIOD_M
    assert max(checked.tangent) < TANGENT_VELOCITY_M_S
    assert max(checked.before) < DRIFT_BEFORE_PROJECTION_M


@pytest.mark.parametrize("backend", ["python", "native"])
def test_the_multirate_assembly_brings_a_state_off_the_closures_back_onto_them(distributed,
                                                                              backend):
    """A fresh plant (no factorisation from a last assembly) handed a state 1 mrad off the
    closures on every passive joint: Newton converges quadratically, so one step leaves
    a residual of order (1e-3)^2 m and it takes two or three to reach round-off. The period
    must end on the closures like any other."""
    from delta_pin.simulation.plants import make_plant

    if backend == "native":
        from delta_pin.kernel import kernel_status

        if kernel_status() != "available":
            pytest.skip(f"compiled kernel {kernel_status()}")
    plant, _ = make_plant(distributed, FrictionParameters(), backend)
    state = distributed.full_state(np.array([0.2, -0.1, 0.3]))
    q = state.q.copy()
    q[distributed.idx_pas] += 1e-3
    assert np.linalg.norm(distributed._closure_residual(q)) > 1e-4
    tau = distributed.inverse_dynamics(state.theta, np.zeros(3), np.zeros(3))
    out = plant.advance_multirate(q, state.v, tau, 1e-3)
    assert out.residual_before < CLOSURE_AFTER_PERIOD_M
    assert np.linalg.norm(distributed._closure_residual(out.q)) < CLOSURE_AFTER_PERIOD_M


class _ConstantAcceleration:
    """A hand-made RK4 plant: two actuated joints, a constant acceleration ``a``.

    RK4 is exact here, so the five stage rates of a step from v are v, v + a h/2 (twice),
    v + a h (twice): the friction-band test can be worked out by hand.
    """

    def __new__(cls, a, friction):
        from delta_pin.simulation.plant import RK4Plant

        class Plant(RK4Plant):
            def __init__(self):
                self._act = np.array([0, 1])
                self._init_friction(friction)

            def acceleration(self, q, v, tau):
                self.evaluations = getattr(self, "evaluations", 0) + 1
                return np.asarray(a, dtype=float)

            def project(self, q, v):
                return q, v, 0.0

            def platform_position(self, q):
                return np.zeros(3)

        return Plant()


def _two_joints(g4, g5):
    return FrictionParameters(gamma1=(0.0, 0.0), gamma2=(1.0, 1.0), gamma3=(1.0, 1.0),
                              gamma4=g4, gamma5=g5, gamma6=(0.0, 0.0))


@pytest.mark.parametrize(("v0", "a", "g4", "g5", "band", "expected"), [
    # rates -0.5 .. 0.5 on joint 1: a sign change
    ((-0.5, 2.0), (1.0, 0.0), (0.1, 0.1), (1.0, 1.0), 0.5, True),
    # both joints far from zero (|w| g5 = 2 and 3 against a band of 1), one negative
    ((-1.0, 1.0), (-1.0, 2.0), (0.1, 0.1), (2.0, 3.0), 1.0, False),
    # joint 2 within the band: |w| g5 = 0.5 * 4 = 2 < 3
    ((-1.0, 0.5), (-1.0, 1.0), (0.1, 0.1), (2.0, 4.0), 3.0, True),
    # exactly on the band's edge (0.25 * 4 = 1.0, not below 1.0)
    ((0.25, 1.0), (1.0, 1.0), (0.1, 0.1), (4.0, 4.0), 1.0, False),
    # a band of 0 turns the test off, whatever the rates
    ((-0.5, 2.0), (1.0, 0.0), (0.1, 0.1), (1.0, 1.0), 0.0, False),
    # a sign change between stages, none of them near zero: -0.6, -0.15, -0.15, 0.3, 0.3
    # with |w| g5 >= 0.15 against a band of 0.1
    ((-0.6, 2.0), (0.9, 0.0), (0.1, 0.1), (1.0, 1.0), 0.1, True),
    # a sign change on a joint with no sharp friction term (g4 = 0) asks for nothing
    ((-0.5, 1.0), (1.0, 0.0), (0.0, 0.1), (1.0, 1.0), 0.5, False),
])
def test_the_rk4_friction_band_test_by_hand(v0, a, g4, g5, band, expected):
    plant = _ConstantAcceleration(a, _two_joints(g4, g5))
    q, v = np.zeros(2), np.array(v0, dtype=float)
    q1, v1, in_band = plant.step(q, v, np.zeros(2), 1.0, None, band)
    assert in_band is expected
    np.testing.assert_allclose(v1, v + np.array(a), rtol=1e-15)  # exact for constant a
    np.testing.assert_allclose(q1, v + 0.5 * np.array(a), rtol=1e-15)
    assert plant.step(q, v, np.zeros(2), 1.0)[2] is False  # no band given: no test


def test_a_period_refines_exactly_the_steps_that_touch_the_band():
    """Joint 1 starts at -1 rad/s and gains 1 rad/s per second: over 4 steps of 0.5 s its
    rate crosses zero in step 2 only (-0.5 -> 0), and sits at 0 at the start of step 3,
    so steps 2 and 3 are refined; with refine = 1 nothing is."""
    plant = _ConstantAcceleration((1.0, 0.0), _two_joints((0.1, 0.0), (1e-3, 1.0)))
    q, v = np.zeros(2), np.array([-1.0, 5.0])
    out = plant.advance(q, v, np.zeros(2), 2.0, 4, refine=3, band=1e-9)
    assert plant.refined_steps == 2
    np.testing.assert_allclose(out.v, [1.0, 5.0], rtol=1e-14)
    np.testing.assert_allclose(out.a_start, [1.0, 0.0])
    plant.refined_steps = 0
    plant.advance(q, v, np.zeros(2), 2.0, 4, refine=2, band=1e-9)
    assert plant.refined_steps == 2
    plant.refined_steps = 0
    plant.advance(q, v, np.zeros(2), 2.0, 4, refine=1, band=3.0)
    plant.advance(q, v, np.zeros(2), 2.0, 4)  # the default: no refinement
    assert plant.refined_steps == 0


@pytest.mark.parametrize(("v0", "refine", "expected"), [
    # no step refined: the period's first stage once (the logged acceleration), reused by
    # the first step (3 more), then 4 a step: 1 + 3 + 3 * 4
    (-5.0, 3, 16),
    # step 1 crosses zero (-0.25 -> 0.25) and is redone as 3 steps, the first of which
    # reuses the same first stage: 1 + 3 (the trial) + (3 + 4 + 4) + 3 * 4
    (-0.25, 3, 27),
    # the same with refine = 1: no refinement, whatever the band
    (-0.25, 1, 16),
])
def test_a_period_evaluates_the_dynamics_as_often_as_rk4_needs(v0, refine, expected):
    """RK4 evaluates the dynamics four times a step; the first stage of a period is the one
    the simulator logs, so it is computed once and reused by the step (and by the first of
    its refined steps) that starts there."""
    plant = _ConstantAcceleration((1.0, 0.0), _two_joints((0.1, 0.0), (1e-3, 1.0)))
    plant.advance(np.zeros(2), np.array([v0, 5.0]), np.zeros(2), 2.0, 4, refine=refine,
                  band=1e-9)
    assert plant.evaluations == expected


@pytest.mark.parametrize("backend", ["python", "native"])
def test_a_frictionless_run_is_never_refined(distributed, backend):
    """No friction, no band: the refinement (which only costs) never fires, on either
    plant and scheme."""
    import os

    from delta_pin.simulation.plants import make_plant

    if backend == "native" and os.environ.get("DELTA_PIN_NO_NATIVE"):
        pytest.skip("compiled kernel disabled by DELTA_PIN_NO_NATIVE")
    plant, used = make_plant(distributed, FrictionParameters.none(), backend)
    assert used == backend
    for scheme in ("multirate", "rk4"):
        settings = SimulationSettings(duration=0.05, scheme=scheme, backend=backend)
        simulate(distributed, PDController(), None, settings, FrictionParameters.none(),
                 plant=plant)
    assert plant.refined_steps == 0


def test_a_non_finite_rate_is_caught_by_the_projection(distributed):
    """Finite angles with a NaN rate: the projection refuses the state, naming it."""
    from delta_pin.exceptions import NonFiniteError

    plant = ClosedChainPlant(distributed)
    state = distributed.full_state(np.array([0.1, 0.2, 0.3]))
    v = state.v.copy()
    v[distributed.idx_act[1]] = np.nan
    with pytest.raises(NonFiniteError, match=r"plant state.*theta=\[0\.1"):
        plant.project(state.q, v)
    q, w, before = plant.project(state.q, state.v)  # the same state, finite: accepted
    assert before < 1e-12 and np.all(np.isfinite(w))


def _hand_result(n=3000, dt=1e-3, settings=None, offset=0.05):
    """A result filled by hand: a sine error on joint 1, a constant torque, an observer
    whose x1_hat sits ``offset`` rad from theta throughout."""
    config = {"known_inertia_kg_m2": [2.0, 2.0, 2.0]}
    if settings is not None:
        config["settings"] = settings
    r = SimulationResult.empty(n, config)
    r.t[:] = np.arange(n) * dt
    r.theta_ref[:] = [0.3, -0.2, 0.1]
    r.theta[:] = r.theta_ref
    r.theta[:, 0] += 0.01 * np.sin(2 * np.pi * r.t)  # whole periods: RMS 0.01 / sqrt(2)
    r.platform_ref[:] = [0.0, 0.0, -0.3]
    r.platform[:] = r.platform_ref + [0.0, 0.003, 0.0]  # 3 mm off throughout
    r.tau[:] = [1.0, -2.0, 0.5]
    r.zeta[:] = [0.4, -0.8, 0.2]
    r.zeta_hat[:] = r.zeta + 0.1
    r.x1_hat[:] = r.theta + offset
    r.closure_residual[:] = 1e-15
    return r


def test_metrics_against_hand_values():
    m = compute_metrics(_hand_result(), noise_std=0.0)
    assert m.joint_error_rms[0] == pytest.approx(0.01 / np.sqrt(2), rel=1e-6)
    assert m.joint_error_rms[1:] == [0.0, 0.0]
    assert m.joint_error_rms_last_second[0] == pytest.approx(0.01 / np.sqrt(2), rel=1e-3)
    assert m.joint_error_max[1:] == [0.0, 0.0]
    assert m.ee_error_rms_mm == pytest.approx(3.0, rel=1e-9)
    assert m.ee_error_max_mm == pytest.approx(3.0, rel=1e-9)
    assert m.ee_error_rms_last_second_mm == pytest.approx(3.0, rel=1e-9)
    assert m.torque_rms == pytest.approx([1.0, 2.0, 0.5], rel=1e-12)
    assert m.torque_peak == pytest.approx([1.0, 2.0, 0.5], rel=1e-12)
    assert m.closure_residual_max == 1e-15
    assert m.chattering_index == [0.0, 0.0, 0.0]
    assert m.zeta_error_rms_whole_run == pytest.approx([0.1] * 3, rel=1e-12)
    assert m.rho_measured == pytest.approx(0.8 / 2.0, rel=1e-12)  # max |zeta| / I
    assert m.duration == pytest.approx(3.0, rel=1e-12)
    # 0.05 rad from theta is outside the 1e-3 rad floor all run: never converged.
    assert m.observer_convergence_time is None and m.zeta_error_rms is None


def test_the_convergence_band_widens_with_the_runs_own_noise():
    """3 sigma of the recorded noise: a variance of 1e-3 rad^2 gives 0.095 rad, which holds
    an observer 0.05 rad off from the first sample; without a recorded noise the 1e-3 rad
    floor applies and it never converges."""
    noisy = compute_metrics(_hand_result(settings={"noise_variance": 1e-3}))
    assert noisy.observer_convergence_time == 0.0
    assert noisy.zeta_error_rms == pytest.approx([0.1] * 3, rel=1e-12)
    for settings in (None, {}):
        assert compute_metrics(_hand_result(settings=settings)).observer_convergence_time \
            is None


def test_metrics_need_two_samples():
    compute_metrics(_hand_result(n=2), noise_std=0.0)
    with pytest.raises(ValueError, match="a result with 1 samples has no metrics; "
                                         "expected at least 2"):
        compute_metrics(_hand_result(n=1), noise_std=0.0)


def test_the_last_second_is_the_last_thousand_samples_at_1_ms():
    """A spike exactly one second before the last sample lies outside the last second; one
    sample later it lies inside."""
    n = 3000
    outside = _hand_result(n=n)
    outside.theta[:] = outside.theta_ref
    outside.theta[n - 1001, 2] += 0.5
    m = compute_metrics(outside, noise_std=0.0)
    assert m.joint_error_max[2] == pytest.approx(0.5) and m.joint_error_max_last_second[2] == 0
    inside = _hand_result(n=n)
    inside.theta[:] = inside.theta_ref
    inside.theta[n - 1000, 2] += 0.5
    assert compute_metrics(inside, noise_std=0.0).joint_error_max_last_second[2] == \
        pytest.approx(0.5)


def test_the_convergence_time_is_the_sample_after_the_last_one_outside_the_band():
    """x1_hat 0.11 rad off until sample 700, then on theta: converged at t[701]. And 0.11
    rad is outside 3 sigma (0.095 rad) of a 1e-3 rad^2 noise, inside 4 sigma."""
    r = _hand_result(n=3000, settings={"noise_variance": 1e-3}, offset=0.0)
    r.x1_hat[:701] += 0.11
    m = compute_metrics(r)
    assert m.observer_convergence_time == pytest.approx(r.t[701], abs=1e-15)
    r.x1_hat[:] = r.theta + 0.11
    assert compute_metrics(r).observer_convergence_time is None  # 3 sigma, not 4
    # Settled for exactly the last fifth of the run (from sample 2400 of 3000) counts;
    # one sample later does not.
    for settled, expected in ((2400, r.t[2400]), (2401, None)):
        r.x1_hat[:] = r.theta
        r.x1_hat[:settled] += 0.11
        assert compute_metrics(r).observer_convergence_time == expected


def test_rho_without_a_recorded_inertia_is_per_unit_inertia_and_duration_counts_samples():
    r = _hand_result(n=2000)
    del r.config["known_inertia_kg_m2"]
    r.t[:] = 0.5 + np.arange(2000) * 1e-3  # a run logged from t = 0.5 s
    m = compute_metrics(r, noise_std=0.0)
    assert m.rho_measured == pytest.approx(0.8, rel=1e-12)  # max |zeta| / 1 kg m^2
    for joint in range(3):  # 1 kg m^2 on every joint: whichever joint holds the largest
        r.zeta[:] = 0.1
        r.zeta[:, joint] = 0.9
        assert compute_metrics(r, noise_std=0.0).rho_measured == pytest.approx(0.9)
    assert m.duration == pytest.approx(2.0, rel=1e-12)


def test_the_sharpest_rate_constant_of_each_joints_friction():
    """Per joint, the steepest tanh: g5 where there is a Coulomb term, max(g2, g3) where
    the Stribeck term lives (g1 > 0 and g2 != g3), 0 for none."""
    from delta_pin.simulation.plant import sharp_rates

    friction = FrictionParameters(gamma1=(0.0, 0.2, 0.2, 0.3), gamma2=(50.0, 50.0, 400.0, 80.0),
                                  gamma3=(50.0, 10.0, 10.0, 80.0), gamma4=(0.1, 0.1, 0.0, 0.0),
                                  gamma5=(100.0, 100.0, 100.0, 100.0),
                                  gamma6=(0.01, 0.01, 0.01, 0.01))
    # joint 1: Coulomb only; 2: Stribeck, g5 steeper; 3: Stribeck alone, g2 = 400;
    # 4: g2 = g3, so no Stribeck term, and no Coulomb term: viscous only.
    np.testing.assert_array_equal(sharp_rates(friction), [100.0, 100.0, 400.0, 0.0])
    # A Stribeck term of small amplitude (g1 |g2 - g3| = 0.58 N m, under 1) still counts.
    weak = FrictionParameters(gamma1=(0.002,), gamma2=(300.0,), gamma3=(10.0,),
                              gamma4=(0.0,), gamma5=(100.0,), gamma6=(0.01,))
    np.testing.assert_array_equal(sharp_rates(weak), [300.0])


def test_the_plant_keeps_a_weak_stribeck_term(distributed):
    """The Python plant's friction at three rates against the law evaluated by hand: a Stribeck
    term of amplitude g1 |g2 - g3| = 0.76 N m (under 1) on every joint, with g2 = g4 (so a
    flag read off g4 instead of g3 would drop it), and the Table I default kept as given."""
    friction = FrictionParameters(gamma1=(0.02,) * 3, gamma2=(2.0,) * 3, gamma3=(40.0,) * 3,
                                  gamma4=(2.0,) * 3, gamma5=(100.0,) * 3,
                                  gamma6=(0.01,) * 3)
    plant = ClosedChainPlant(distributed, friction)
    assert plant.friction is friction
    assert ClosedChainPlant(distributed).friction == FrictionParameters()
    w = np.array([0.01, -0.03, 0.05])
    by_hand = [0.02 * (math.tanh(2 * x) - math.tanh(40 * x)) + 2.0 * math.tanh(100 * x) + 0.01 * x
               for x in w]
    np.testing.assert_allclose(plant.friction_torque(w), by_hand, rtol=1e-14, atol=0)
    # The Stribeck term is a visible share of it: 0.02 (tanh 0.02 - tanh 0.4) = -7.2e-3 N m.
    assert abs(plant.friction_torque(w)[0] - (2.0 * math.tanh(1.0) + 1e-4)) > 7e-3


@pytest.mark.parametrize("indices, expected", [
    ([0, 3, 6], slice(0, 7, 3)), ([2, 3, 4, 5], slice(2, 6, 1)), ([0, 3, 7], None),
    ([6, 3, 0], None), ([1], None), ([4, 4], None)])
def test_the_actuated_indices_become_a_slice_only_where_they_read_the_same(indices, expected):
    """The loop reads the actuated coordinates through a slice where they are evenly spaced
    and increasing; the slice must read exactly the indexed entries, and anything else
    (uneven, decreasing, repeated, single) stays an index array."""
    from delta_pin.simulation.simulator import _index

    got = _index(np.array(indices))
    if expected is None:
        assert isinstance(got, np.ndarray) and got.tolist() == indices
    else:
        assert got == expected
    q = np.arange(10.0) ** 2
    assert q[got].tolist() == q[indices].tolist()
