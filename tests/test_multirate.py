"""The multirate scheme against independent references: its parts, one period, a run."""

import dataclasses
import os

import numpy as np
import pinocchio as pin
import pytest

from delta_pin import FrictionParameters, ParameterError
from delta_pin.controllers import PDController
from delta_pin.simulation.multirate import ASSEMBLY_TOLERANCE
from delta_pin.simulation.plant import ClosedChainPlant
from delta_pin.simulation.settings import SimulationSettings
from delta_pin.simulation.simulator import simulate

LINEARITY = 1e-12  # K from the factorisation against differences of constraintDynamics
ONE_PERIOD_RAD = 1e-9  # one period against RK4 at 2 us steps, theta
ONE_PERIOD_RATE = 1e-6  # the same, theta_dot [rad/s]: set by friction_resolution 0.5
KERNEL_AGREES = 1e-13  # compiled kernel against the Python reference, relative
NODE_AGREES = 1e-12  # the kernel's null-space node against constraintDynamics, relative
CLOSURE_M = 1e-13  # the state's closure residual: assembled to the Newton tolerance
RCOND_AGREES = 1e-10  # the kernel's 1 / cond_1 of the passive block against numpy's


def _kernel_plant(model, friction=None):
    from delta_pin.kernel import kernel_status
    from delta_pin.simulation.native import NativePlant

    if os.environ.get("DELTA_PIN_NO_NATIVE"):
        pytest.skip("compiled kernel disabled by DELTA_PIN_NO_NATIVE")
    assert kernel_status() == "available", kernel_status()
    return NativePlant(model, friction)


@pytest.fixture
def state(distributed):
    return distributed.full_state(np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.004, 0.2]))


def test_node_is_the_linear_response_of_constraint_dynamics(distributed, state):
    """alpha and K from one call and its factorisation equal tau = 0 and unit-torque calls."""
    plant = ClosedChainPlant(distributed, FrictionParameters.none())
    node = plant.node(state.q, state.v)
    nv = distributed.model.nv

    def cd(tau_act):
        tau = np.zeros(nv)
        tau[distributed.idx_act] = tau_act
        return pin.constraintDynamics(distributed.model, distributed.constraint_data_tree,
                                      state.q, state.v, tau, distributed.constraint_models,
                                      distributed.constraint_datas,
                                      distributed.proximal_settings).copy()

    a0 = cd(np.zeros(3))
    np.testing.assert_allclose(node.a, a0, rtol=0, atol=LINEARITY)
    for j in range(3):
        np.testing.assert_allclose(node.K[:, j], cd(np.eye(3)[j]) - a0, rtol=0,
                                   atol=LINEARITY * 100)
    # The actuated block is the inverse of the reduced mass matrix of the model.
    mass = distributed.dynamics(state.theta, state.theta_dot)[0]
    np.testing.assert_allclose(node.K[distributed.idx_act] @ mass, np.eye(3), rtol=0, atol=1e-10)


@pytest.mark.parametrize("rates", [[0.5, -0.004, 0.2], [0.0, 0.0, 0.0], [-1.0, 0.8, 0.02]])
def test_one_period_matches_fine_rk4_on_the_tree(distributed, rates):
    """One period with the rates in and out of the friction band, against the other scheme
    at a step 125 times finer."""
    plant = ClosedChainPlant(distributed)
    s = distributed.full_state(np.array([0.1, 0.2, -0.1]), np.array(rates))
    tau = np.array([3.0, -2.0, 1.0])
    a = plant.advance_multirate(s.q, s.v, tau, 1e-3)
    b = plant.advance(s.q, s.v, tau, 1e-3, 500)
    act = distributed.idx_act
    np.testing.assert_allclose(a.q[act], b.q[act], rtol=0, atol=ONE_PERIOD_RAD)
    np.testing.assert_allclose(a.v[act], b.v[act], rtol=0, atol=ONE_PERIOD_RATE)
    np.testing.assert_allclose(a.a_start, b.a_start, rtol=0, atol=1e-10)
    assert a.residual_before < CLOSURE_M
    assert plant.closure_residual(a.q) < CLOSURE_M
    # v is on the closures' tangent space at the assembled q: J v = 0.
    r, jac = plant.closure_terms(a.q)
    assert np.linalg.norm(jac @ a.v) < 1e-12


def test_assembly_reaches_the_tolerance_from_a_rough_guess(distributed, state):
    plant = ClosedChainPlant(distributed)
    q = state.q.copy()
    q[distributed.idx_pas] += 1e-4
    q2, v2, residual = plant.assemble(q, state.v)
    assert residual <= ASSEMBLY_TOLERANCE
    np.testing.assert_allclose(q2, state.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v2, state.v, rtol=0, atol=1e-12)


def test_assembly_stops_where_the_closures_hold_or_after_max_newton_steps(distributed, state):
    """From an assembled state, one residual evaluation and no step: q comes back bit for
    bit. From passive joints 0.5 rad off, Newton's residuals run 1.4, 0.49, 0.40, 0.29,
    0.045, 3.8e-3, 6.8e-6, 5.6e-11 m (measured): the cap of MAX_NEWTON = 6 steps stops it
    between 1e-7 and 1e-4 m, seven evaluations in all."""
    from delta_pin.simulation.multirate import MAX_NEWTON

    plant = ClosedChainPlant(distributed)
    calls = []
    terms = plant.closure_terms
    plant.closure_terms = lambda q: calls.append(1) or terms(q)
    q, _, residual = plant.assemble(state.q, state.v)
    assert len(calls) == 1 and residual <= ASSEMBLY_TOLERANCE
    np.testing.assert_array_equal(q, state.q)
    far = state.q.copy()
    far[distributed.idx_pas] += 0.5
    calls.clear()
    _, _, residual = plant.assemble(far, state.v)
    assert MAX_NEWTON == 6 and len(calls) == MAX_NEWTON + 1
    assert 1e-7 < residual < 1e-4


@pytest.mark.parametrize("off", [0.0, 1e-6])
def test_null_space_node_equals_the_constraint_dynamics_node(distributed, state, off):
    """The kernel's node (world-frame RNEA and CRBA projected on the closures' null space)
    equals constraintDynamics and its factorisation, on the closures and off them (the
    predicted nodes are off by the predictor's error, here exaggerated to 1e-6 rad)."""
    plant = _kernel_plant(distributed, FrictionParameters.none())
    rng = np.random.default_rng(3)
    reference = ClosedChainPlant(distributed, FrictionParameters.none())
    for _ in range(5):
        theta, w = rng.uniform(-0.4, 0.4, 3), rng.uniform(-3.0, 3.0, 3)
        s = distributed.full_state(theta, w)
        q, v = s.q.copy(), s.v.copy()
        q[distributed.idx_pas] += off * rng.standard_normal(len(distributed.idx_pas))
        v[distributed.idx_pas] += off * rng.standard_normal(len(distributed.idx_pas))
        a, k = plant.node(q, v)
        a_cd, k_cd = plant.node(q, v, "constraint_dynamics")
        py = reference.node(q, v)
        for x, y in ((a, a_cd), (k, k_cd), (a, py.a), (k, py.K)):
            np.testing.assert_allclose(x, y, rtol=0, atol=NODE_AGREES * np.abs(y).max())
    with pytest.raises(ParameterError, match="null_space or constraint_dynamics"):
        plant.node(q, v, "aba")


def test_kernel_matches_the_python_reference(distributed, state):
    plant_c, plant_py = _kernel_plant(distributed), ClosedChainPlant(distributed)
    nodes = []  # the Python plant's node evaluations, counted
    node = plant_py.node
    plant_py.node = lambda q, v: nodes.append(1) or node(q, v)
    tau = np.array([3.0, -2.0, 1.0])
    q, v, qc, vc = state.q, state.v, state.q, state.v
    for k in range(3):  # the second and third periods start from the cached node
        a = plant_py.advance_multirate(q, v, tau * (-1) ** k, 1e-3, 1, 4, 16, 3.0, 0.5)
        b = plant_c.advance_multirate(qc, vc, tau * (-1) ** k, 1e-3, 1, 4, 16, 3.0, 0.5)
        for x, y in ((a.q, b.q), (a.v, b.v), (a.a_start, b.a_start), (a.platform, b.platform)):
            np.testing.assert_allclose(x, y, rtol=KERNEL_AGREES, atol=KERNEL_AGREES)
        q, v, qc, vc = a.q, a.v, b.q, b.v
    assert plant_c.evaluations == len(nodes) == 3 * 3 + 1  # three a period, one first start
    assert 0 < b.rcond <= 1
    # The step counts reach the kernel as doubles: anything but a positive integer is refused.
    for bad in ({"intervals": 1.5}, {"steps": 0}, {"refine": "16"}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            plant_c.advance_multirate(q, v, tau, 1e-3, **bad)


@pytest.mark.parametrize(("theta", "rates"), [([0.1, 0.2, -0.1], [0.5, -0.004, 0.2]),
                                              ([0.3, -0.2, 0.5], [0.0, 0.0, 0.0])])
def test_kernel_rcond_is_the_passive_blocks_exact_one_norm_condition(distributed, theta, rates):
    """The guard's number: 1 / cond_1(J_p) of the end state, from numpy on the model's J.
    At the second state Eigen's estimate of it (the kernel's until 2026-12-18) read 26% high,
    so only the exact number passes there."""
    plant_c, plant_py = _kernel_plant(distributed), ClosedChainPlant(distributed)
    state = distributed.full_state(np.array(theta), np.array(rates))
    out = plant_c.advance_multirate(state.q, state.v, np.array([3.0, -2.0, 1.0]), 1e-3)
    _, jac = plant_py.closure_terms(out.q)
    expected = 1.0 / np.linalg.cond(jac[:, distributed.idx_pas], 1)
    assert out.rcond == pytest.approx(expected, rel=RCOND_AGREES)


def _rcond_along_a_path(model, floor=None, periods=120):
    """The kernel's rcond and numpy's exact 1 / cond_1 of the passive block, period by period,
    on a swing from (0.1, 0.2, -0.1) under alternating torques."""
    plant_c, plant_py = _kernel_plant(model), ClosedChainPlant(model)
    if floor is not None:
        plant_c._lib.dp_plant_set_rcond_floor(plant_c._handle, floor)
    state = model.full_state(np.array([0.1, 0.2, -0.1]), np.array([2.0, -1.5, 1.0]))
    q, v, reported, exact = state.q, state.v, [], []
    for k in range(periods):
        tau = np.array([4.0, -3.0, 2.0]) * (1 if (k // 40) % 2 == 0 else -1)
        out = plant_c.advance_multirate(q, v, tau, 1e-3)
        _, jac = plant_py.closure_terms(out.q)
        reported.append(out.rcond)
        exact.append(1.0 / np.linalg.cond(jac[:, model.idx_pas], 1))
        q, v = out.q, out.v
    return np.array(reported), np.array(exact)


def test_the_kernels_rcond_is_a_certified_lower_bound_above_the_guards_floor(distributed):
    """Above the guard's floor the kernel may report (1 - delta) / (|A| |X0|), X0 the inverse
    of an earlier block and delta = |X0| |A - A0| <= 1/2: never above the exact number and
    within a factor (1 - 1/2) / (1 + 1/2) of it. Most periods report the bound (the inverse
    is formed again only when the block has moved), so the branch is exercised."""
    reported, exact = _rcond_along_a_path(distributed)
    assert np.all(reported <= exact * (1 + RCOND_AGREES))
    assert np.all(reported >= exact / 3.0)
    bounded = np.abs(reported / exact - 1) > RCOND_AGREES
    assert 0.5 < bounded.mean() < 1.0  # the bound, yet the inverse formed again at times


def test_the_kernels_rcond_is_exact_wherever_it_falls_below_the_floor(distributed):
    """With the floor above every block's number (1), each period reports numpy's exact
    1 / cond_1, so a guard at the floor decides on the exact number."""
    reported, exact = _rcond_along_a_path(distributed, floor=1.0, periods=40)
    np.testing.assert_allclose(reported, exact, rtol=RCOND_AGREES)


def test_the_logged_acceleration_is_exact_at_the_logged_state(distributed):
    """theta_ddot of every sample (the true zeta) comes from a node at the assembled state."""
    r = simulate(distributed, PDController(), settings=SimulationSettings(duration=0.2))
    plant = ClosedChainPlant(distributed)
    worst = 0.0
    for k in range(0, r.n, 37):
        s = distributed.full_state(r.theta[k], r.theta_dot[k])
        a = plant.acceleration(s.q, s.v, r.tau[k])[distributed.idx_act]
        worst = max(worst, float(np.max(np.abs(a - r.theta_ddot[k]))))
    assert worst < 1e-9


def test_settings_validate_and_resolve_the_scheme():
    s = SimulationSettings()
    assert s.integration() == {"scheme": "multirate", "substeps": 1, "friction_steps": 4,
                               "friction_refine": 16, "friction_band": 3.0,
                               "friction_resolution": 0.5}
    assert s.integration("rk4")["substeps"] == 4
    assert dataclasses.replace(s, substeps=3).integration("rk4")["substeps"] == 3
    slow = SimulationSettings(sample_period=5e-3)  # the plant step stays at 1 ms / 0.25 ms
    assert (slow.integration()["substeps"], slow.integration("rk4")["substeps"]) == (5, 20)
    fast = SimulationSettings(sample_period=5e-4)
    assert (fast.integration()["substeps"], fast.integration("rk4")["substeps"]) == (1, 2)
    with pytest.raises(ParameterError, match="friction_steps"):
        SimulationSettings(friction_steps=5)
    with pytest.raises(ParameterError, match="scheme"):
        SimulationSettings(scheme="euler")
    with pytest.raises(ParameterError, match="friction_resolution"):
        SimulationSettings(friction_resolution=0.0)


def test_kernel_assembles_a_state_far_from_the_last_one(distributed, state):
    """The assembly's chord steps reuse the last factorisation; from a far state they must
    not spoil Newton."""
    plant = _kernel_plant(distributed)
    plant.advance_multirate(state.q, state.v, np.zeros(3), 1e-3)
    far = distributed.full_state(np.array([-0.6, 0.7, 0.3]), np.array([2.0, -1.5, 0.5]))
    out = plant.advance_multirate(far.q, far.v, np.array([5.0, -5.0, 2.0]), 1e-3)
    assert out.residual_before < CLOSURE_M
    reference = ClosedChainPlant(distributed).advance_multirate(
        far.q, far.v, np.array([5.0, -5.0, 2.0]), 1e-3)
    np.testing.assert_allclose(out.q, reference.q, rtol=0, atol=1e-12)


def test_kernel_assembly_closes_a_far_guess_by_newton_within_its_cap(distributed):
    """The assembly's chord steps reuse the last factorisation; from a guess 0.5 rad off
    (ReducedTerms' warm start, its actuated angles moved) they gain a digit or so, and
    Newton needs three steps more. The kernel call itself is tested, without the Python
    fallback to a fresh assembly that ReducedTerms adds."""
    from delta_pin.kernel import ReducedTerms

    terms = ReducedTerms(distributed)
    terms(np.array([0.1, 0.2, -0.1]), np.zeros(3))
    terms._theta[:] = [0.5, -0.3, 0.4]  # the passive joints left at the last assembly
    assert terms._call() == 0
    assert ClosedChainPlant(distributed).closure_residual(terms._q) < CLOSURE_M
    np.testing.assert_array_equal(terms._q[distributed.idx_act], [0.5, -0.3, 0.4])


REDUCED_TERMS_REL = 1e-12  # compiled M and C w + G against DeltaModel.dynamics, relative


def test_compiled_reduced_terms_match_the_model(params):
    from delta_pin import DeltaModel
    from delta_pin.kernel import ReducedTerms

    model = DeltaModel.from_parameters(params.replace(payload_mass=0.3), "distributed")
    _kernel_plant(model)  # skips without the kernel
    terms = ReducedTerms(model)
    rng = np.random.default_rng(1)
    theta = np.array([0.1, 0.2, -0.1])
    for k in range(50):
        theta = theta + rng.normal(0.0, 0.003, 3)
        if k == 25:
            theta = np.array([0.6, -0.5, 0.4])  # a jump: the warm start must recover
        w = rng.normal(0.0, 1.0, 3)
        mass, h = terms(theta, w)
        m2, c2, g2 = model.dynamics(theta, w)
        assert np.max(np.abs(mass - m2)) < REDUCED_TERMS_REL * np.max(np.abs(m2))
        assert np.max(np.abs(h - (c2 + g2))) < REDUCED_TERMS_REL * np.max(np.abs(c2 + g2))


def test_computed_torque_gives_the_same_torque_compiled_or_not(distributed, lumped):
    from delta_pin.controllers import ComputedTorqueController

    _kernel_plant(distributed)
    for model, compiled in ((distributed, True), (lumped, True)):  # lumped: massless links
        ctl = ComputedTorqueController(model, FrictionParameters())
        ctl.reset(1e-3)
        assert (ctl._terms is not None) == compiled
        args = (0.0, np.array([0.1, 0.2, -0.1]), np.array([0.11, 0.19, -0.1]),
                np.array([0.2, 0.0, -0.1]), np.zeros(3))
        tau = ctl.update(*args)
        ctl.reset(1e-3)
        ctl._terms = None  # the Python path
        np.testing.assert_allclose(ctl.update(*args), tau, rtol=1e-12, atol=1e-12)
    # Before any reset the model's terms come from the model itself.
    theta, w = np.array([0.1, 0.2, -0.1]), np.array([0.3, -0.2, 0.1])
    mass, coriolis, grav = distributed.dynamics(theta, w)
    got = ComputedTorqueController(distributed).model_terms(theta, w)
    np.testing.assert_array_equal(got[0], mass)
    np.testing.assert_array_equal(got[1], coriolis + grav)


def test_a_plant_with_massless_links_is_refused_clearly(lumped):
    from delta_pin import ModelError

    with pytest.raises(ModelError, match=r"^plant model 'generated:lumped' \(lumped masses\): "
                                         r"its tree mass matrix is singular.*distributed mass "
                                         r"model"):
        ClosedChainPlant(lumped)
    with pytest.raises(ModelError, match="singular"):
        simulate(lumped, PDController(), settings=SimulationSettings(duration=0.01))


@pytest.mark.parametrize(("intervals", "steps", "refine", "band", "resolution"),
                         [(2, 4, 16, 3.0, 0.5), (3, 2, 5, 3.0, 0.25), (1, 6, 1, 3.0, 0.5),
                          (1, 4, 16, 0.5, 0.5), (1, 4, 16, 0.0, 0.5), (2, 4, 16, 3.0, 4.0)])
def test_kernel_and_python_agree_on_every_step_count_and_on_what_they_refine(
        distributed, state, intervals, steps, refine, band, resolution):
    """Two implementations of the scheme (Python, C++) from a joint at -0.004 rad/s, inside
    joint 2's friction band, at step counts and bands other than the defaults: the same
    state to round-off, and the same number of refined fine steps (none when refine = 1 or
    the band is 0). A coarse resolution (4, against g5 w moving by 6.0 to 6.5 in the steps
    that touch the band here) splits each in two. Joint 2's torque pushes its rate through
    zero within the period, so a band of 0 has a crossing to ignore."""
    plant_c, plant_py = _kernel_plant(distributed), ClosedChainPlant(distributed)
    tau = np.array([3.0, 2.0, 1.0])
    args = (2e-3, intervals, steps, refine, band, resolution)
    a = plant_py.advance_multirate(state.q, state.v, tau, *args)
    b = plant_c.advance_multirate(state.q, state.v, tau, *args)
    for x, y in ((a.q, b.q), (a.v, b.v), (a.platform, b.platform)):
        np.testing.assert_allclose(x, y, rtol=KERNEL_AGREES, atol=KERNEL_AGREES)
    assert plant_py.refined_steps == plant_c.refined_steps
    assert (plant_py.refined_steps > 0) is (refine > 1 and band > 0)


def test_the_refined_steps_add_up_over_periods_and_a_nan_torque_is_named(distributed, state):
    """Over two periods the Python scheme's count of refined steps is the kernel's running
    total, not the last period's; a NaN torque ends the period with the state named."""
    from delta_pin.exceptions import NonFiniteError

    plant_c, plant_py = _kernel_plant(distributed), ClosedChainPlant(distributed)
    tau = np.array([3.0, -2.0, 1.0])
    q, v, qc, vc = state.q, state.v, state.q, state.v
    counts = []
    for k in range(2):
        a = plant_py.advance_multirate(q, v, tau * (-1) ** k, 2e-3, 2, 4, 16, 3.0, 0.5)
        b = plant_c.advance_multirate(qc, vc, tau * (-1) ** k, 2e-3, 2, 4, 16, 3.0, 0.5)
        q, v, qc, vc = a.q, a.v, b.q, b.v
        counts.append(plant_py.refined_steps)
        assert plant_py.refined_steps == plant_c.refined_steps
    assert counts[1] > counts[0] > 0  # a running total
    with pytest.raises(NonFiniteError, match=r"^plant state.*theta="):
        plant_py.advance_multirate(q, v, np.array([np.nan, 0.0, 0.0]), 1e-3)


def test_the_kernel_plant_reloads_its_buffers_unless_the_period_continues_the_last(
        distributed, state):
    """The compiled plant skips copying q and v in when they are the last outcome's own
    (read-only) arrays, whose values its buffers still hold. So: continuing from the last
    outcome, or from a copy of it, gives the same bits; starting elsewhere is not mistaken
    for a continuation; and an outcome cannot be changed in place behind the plant's back."""
    friction = FrictionParameters()
    tau = np.array([0.2, -0.1, 0.05])
    plants = [_kernel_plant(distributed, friction) for _ in range(2)]
    first = [p.advance_multirate(state.q, state.v, tau, 1e-3) for p in plants]
    by_view = plants[0].advance_multirate(first[0].q, first[0].v, tau, 1e-3)
    by_copy = plants[1].advance_multirate(first[1].q.copy(), first[1].v.copy(), tau, 1e-3)
    assert np.array_equal(by_view.q, by_copy.q) and np.array_equal(by_view.v, by_copy.v)
    with pytest.raises(ValueError, match="read-only"):
        by_view.q[0] = 0.0
    # From elsewhere: the period from `state` again, as a fresh plant runs it.
    again = plants[0].advance_multirate(state.q, state.v, tau, 1e-3)
    fresh = _kernel_plant(distributed, friction).advance_multirate(state.q, state.v, tau, 1e-3)
    np.testing.assert_allclose(again.q, fresh.q, rtol=0, atol=1e-13)
    assert np.max(np.abs(again.q - by_view.q)) > 1e-6


@pytest.mark.parametrize(("rates", "sharp", "band", "touches", "turn"), [
    # joint 1 changes sign (-0.5 .. 0.5): in the band; its spread 1.0 times g5 = 2
    ([-0.5, -0.2, 0.0, 0.2, 0.5], [2.0, 2.0], 0.5, True, 2.0),
    # both far from zero: min |w| g5 = 0.4 * 2 = 0.8, not below 0.5
    ([0.4, 0.5, 0.6, 0.7, 0.8], [2.0, 2.0], 0.5, False, 0.8),
    # joint 1 near zero: 0.1 * 2 = 0.2 < 0.5
    ([0.1, 0.2, 0.3, 0.4, 0.5], [2.0, 2.0], 0.5, True, 0.8),
    # the same sign change on a joint with no sharp friction term asks for nothing
    ([-0.5, -0.2, 0.0, 0.2, 0.5], [0.0, 2.0], 0.5, False, 0.0),
    # ... but a soft one (g5 = 0.5 s/rad, a Coulomb term turning over within 2 rad/s) does
    ([-0.5, -0.2, 0.0, 0.2, 0.5], [0.5, 2.0], 0.5, True, 0.5),
])
def test_the_multirate_band_test_by_hand(rates, sharp, band, touches, turn):
    """The corrector's band test on five stage rates of joint 1 (joint 2 held at 10 rad/s,
    far outside): in the band when a rate changes sign or comes within band / g5 of zero,
    on a joint with a sharp term only; and the largest spread of g5 w over the stages."""
    from delta_pin.simulation.multirate import MultirateScheme

    class Host(MultirateScheme):
        _sharp = np.array(sharp)

    w = np.column_stack([rates, [10.0] * 5])
    got = Host()._touches(w, band)
    assert got[0] is touches
    assert got[1] == pytest.approx(turn, rel=1e-15)
