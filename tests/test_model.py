import math
import re

import numpy as np
import pinocchio as pin
import pytest

from delta_pin import CodoureyModel, DeltaModel, NonFiniteError, SingularConfigurationError
from delta_pin.exceptions import AssemblyError

LUMPED_REL = 1e-12  # lumped URDF through Pinocchio against Section 2 in closed form
CONSTRAINT_DYNAMICS_REL = 1e-10  # reduced forward dynamics against pin.constraintDynamics
CLOSURE_M = 1e-12
ROUND_TRIP_REL = 1e-12
ENERGY_REL = 1e-12
FD_STEP = 1e-6
FD_REL = 1e-6


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_lumped_model_equals_the_papers_closed_form(lumped, params, sample_states):
    closed = CodoureyModel(params)
    for theta, w, _ in sample_states:
        for a, b in zip(lumped.dynamics(theta, w), closed.dynamics(theta, w), strict=True):
            assert rel(a, b) < LUMPED_REL


def test_reduced_dynamics_equals_constraint_dynamics(distributed, sample_states):
    for theta, w, tau in sample_states:
        state = distributed.full_state(theta, w)
        ddq = distributed.constraint_dynamics(state.q, state.v, tau)
        assert rel(distributed.forward_dynamics(theta, w, tau), ddq[distributed.idx_act]) \
            < CONSTRAINT_DYNAMICS_REL


@pytest.mark.parametrize("which", ["distributed", "lumped"])
def test_mass_matrix_symmetric_positive_definite(request, which, sample_states):
    model = request.getfixturevalue(which)
    for theta, w, _ in sample_states:
        m, _, _ = model.dynamics(theta, w)
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-16)
        assert np.linalg.eigvalsh(m)[0] > 0.5 * model.known_inertia[0, 0]


@pytest.mark.parametrize("which", ["distributed", "lumped"])
def test_inverse_of_forward_dynamics_is_identity(request, which, sample_states):
    model = request.getfixturevalue(which)
    for theta, w, tau in sample_states:
        acc = model.forward_dynamics(theta, w, tau)
        assert rel(model.inverse_dynamics(theta, w, acc), tau) < ROUND_TRIP_REL


def test_kinetic_energy_and_coriolis_skew_identity(distributed, sample_states):
    for theta, w, _ in sample_states[:8]:
        m, c, _ = distributed.dynamics(theta, w)
        ke = distributed.kinetic_energy(theta, w)
        assert abs(0.5 * w @ m @ w - ke) / ke < ENERGY_REL
        m_dot = (distributed.dynamics(theta + FD_STEP * w, w)[0]
                 - distributed.dynamics(theta - FD_STEP * w, w)[0]) / (2 * FD_STEP)
        # Skew symmetry of M_dot - 2C along theta_dot: w^T M_dot w = 2 w^T C w.
        assert abs(w @ m_dot @ w - 2 * w @ c) < FD_REL * abs(w @ m_dot @ w)


def test_gravity_is_gradient_of_potential(distributed, sample_states):
    for theta, _, _ in sample_states[:8]:
        _, _, g = distributed.dynamics(theta, np.zeros(3))
        du = np.array([(distributed.potential_energy(theta + FD_STEP * e)
                        - distributed.potential_energy(theta - FD_STEP * e)) / (2 * FD_STEP)
                       for e in np.eye(3)])
        assert rel(g, du) < FD_REL


def test_gravity_at_reference_pose_independent_formula(lumped, params):
    # At theta = 0 by symmetry J^T z is equal on all joints; arm term g La (ma/2+me+2/3 mb).
    _, _, g = lumped.dynamics(np.zeros(3), np.zeros(3))
    jac = lumped.geometry.jacobian(np.zeros(3))
    m = params.platform_mass + params.lower_arm_mass
    arm = params.gravity * 0.18 * (0.190 / 2 + 0.024 + 2 / 3 * 0.055)
    np.testing.assert_allclose(g, m * params.gravity * jac.T @ [0, 0, 1] - arm, rtol=1e-13)


def test_tree_kinematics_agrees_with_closed_form(distributed, sample_states):
    for theta, w, _ in sample_states:
        state = distributed.full_state(theta, w)
        assert state.closure_residual < CLOSURE_M
        np.testing.assert_allclose(state.platform_position,
                                   distributed.geometry.forward_kinematics(theta), atol=1e-13)
        np.testing.assert_allclose(state.platform_velocity,
                                   distributed.geometry.jacobian(theta) @ w, atol=1e-12)
        np.testing.assert_allclose(distributed.jacobian(theta),
                                   distributed.geometry.jacobian(theta), atol=1e-12)


def test_interface_shapes(distributed):
    theta = np.array([0.1, 0.2, 0.3])
    assert distributed.inverse_kinematics(distributed.forward_kinematics(theta)).shape == (3,)
    m, c, g = distributed.dynamics(theta, np.ones(3))
    assert m.shape == (3, 3) and c.shape == (3,) and g.shape == (3,)
    assert distributed.known_inertia.shape == (3, 3)
    assert distributed.full_state(theta).q.shape == (12,)


def test_coriolis_vanishes_at_rest_and_is_quadratic(distributed):
    theta = np.array([0.2, -0.1, 0.4])
    w = np.array([0.5, -1.0, 2.0])
    _, c0, _ = distributed.dynamics(theta, np.zeros(3))
    _, c1, _ = distributed.dynamics(theta, w)
    _, c2, _ = distributed.dynamics(theta, 3 * w)
    np.testing.assert_allclose(c0, 0, atol=1e-15)
    np.testing.assert_allclose(c2, 9 * c1, rtol=1e-12)


def test_armature_is_the_rotor_inertia(distributed, params):
    idx = distributed.idx_act
    np.testing.assert_allclose(distributed.model.armature[idx], params.rotor_inertia)


def test_lumped_constraint_dynamics_does_not_leak_nan(lumped):
    state = lumped.full_state(np.zeros(3), np.zeros(3))
    with pytest.raises(NonFiniteError, match=r"pin.constraintDynamics accelerations.*"
                                             r"singular.*use dynamics\(\)"):
        lumped.constraint_dynamics(state.q, state.v, np.zeros(3))


def test_singular_configuration_raises(distributed):
    t = -math.acos((0.055 - 0.1) / (0.18 - 0.435))
    with pytest.raises(SingularConfigurationError):
        distributed.jacobian(np.full(3, t))


def test_nan_input_raises(distributed):
    with pytest.raises(NonFiniteError):
        distributed.dynamics(np.array([0.0, math.nan, 0.0]), np.zeros(3))
    with pytest.raises(NonFiniteError):
        distributed.forward_dynamics(np.zeros(3), np.zeros(3), np.array([math.inf, 0, 0]))


def test_warm_start_and_cold_start_agree(distributed):
    theta = np.array([0.4, 0.1, -0.2])
    q_cold = distributed.solve_configuration(theta)
    distributed.solve_configuration(theta + 0.01)
    q_warm = distributed.solve_configuration(theta)
    np.testing.assert_allclose(q_warm, q_cold, atol=1e-12)
    pin.framesForwardKinematics(distributed.model, distributed.data, q_warm)


@pytest.mark.parametrize("mass_model", ["distributed", "lumped"])
def test_a_model_from_parameters_records_its_mass_model_and_parameters(mass_model):
    from delta_pin import DeltaParameters

    params = DeltaParameters(payload_mass=0.1)
    model = DeltaModel.from_parameters(params, mass_model)
    assert model.mass_model == mass_model and model.source == f"generated:{mass_model}"
    assert model.parameters == params
    # The parameters' own I, to the bit (read back off the URDF it differs in the last bit).
    np.testing.assert_array_equal(np.diag(model.known_inertia), [params.known_inertia] * 3)
    # The generated URDF carries these parameters, not the defaults: 0.1 kg more in all.
    default = DeltaModel.from_parameters(DeltaParameters(), mass_model)
    total = sum(i.mass for i in model.model.inertias)
    assert total - sum(i.mass for i in default.model.inertias) == pytest.approx(0.1, abs=1e-12)


def test_a_single_arm_at_its_reach_is_a_serial_singularity(distributed):
    """Arm 1 stretched straight (upper and lower arm in line, 0.615 m from its shoulder at
    1.65 rad) with the other two regular: J loses one singular value only, and the model
    must refuse it by the smallest one (the middle one is 0.08 m/rad)."""
    geometry = distributed.geometry
    t = 1.65
    p = np.array([0.1 - 0.055 + 0.615 * math.cos(t), 0.0, -0.615 * math.sin(t)])
    theta = geometry.inverse_kinematics(p)
    assert theta[0] == pytest.approx(t, abs=1e-9)
    fd = np.column_stack([(geometry.forward_kinematics(theta + 1e-7 * e)
                           - geometry.forward_kinematics(theta - 1e-7 * e)) / 2e-7
                          for e in np.eye(3)])
    sv = np.linalg.svd(fd, compute_uv=False)
    assert sv[1] > 0.05 and sv[2] < 1e-8  # one arm singular, not three
    for jacobian in (distributed.jacobian, geometry.jacobian):
        with pytest.raises(SingularConfigurationError, match="serial"):
            jacobian(theta)


def test_dynamics_that_overflow_are_named(distributed):
    theta = np.array([0.1, 0.2, 0.3])
    with pytest.raises(NonFiniteError, match=r"C theta_dot is not finite for theta=.*0\.2"
                                             r".*theta_dot=.*1\.e\+200"):
        distributed.dynamics(theta, np.full(3, 1e200))


def test_potential_energy_is_m_g_z_summed_over_the_bodies(params):
    """Each body's mass times g times the height of its centre of mass, in a fresh model for
    each pose, against one model asked at two poses in turn."""
    model = DeltaModel.from_parameters(params)
    poses = [np.array([0.3, 0.1, -0.2]), np.zeros(3)]
    asked = [model.potential_energy(theta) for theta in poses]
    for theta, energy in zip(poses, asked, strict=True):
        fresh = DeltaModel.from_parameters(params)
        q = fresh.solve_configuration(theta)
        pin.forwardKinematics(fresh.model, fresh.data, q)
        by_hand = sum(inertia.mass * params.gravity * fresh.data.oMi[j].act(inertia.lever)[2]
                      for j, inertia in enumerate(fresh.model.inertias))
        assert energy == pytest.approx(by_hand, rel=1e-12)
    assert asked[0] != asked[1]


@pytest.mark.parametrize("given", [0.004, (0.004, 0.005, 0.006), np.diag([0.004, 0.005, 0.006])],
                         ids=["scalar", "three_values", "diagonal_matrix"])
def test_the_known_inertia_may_be_given_three_ways(given, params):
    from delta_pin.robot.urdf_writer import urdf_text

    model = DeltaModel(urdf_text(params), known_inertia=given)
    expected = np.diag(np.broadcast_to(np.diag(given) if np.ndim(given) == 2 else given, (3,)))
    np.testing.assert_array_equal(model.known_inertia, expected)


@pytest.mark.parametrize("bad", [(0.004, 0.0, 0.004), (0.004, -0.001, 0.004), (0.004, 0.004),
                                 [[0.004, 1e-4, 0.0], [1e-4, 0.004, 0.0], [0.0, 0.0, 0.004]],
                                 np.ones((3, 3, 1)), [[0.004]], [[0.004, 0.005, 0.006]]],
                         ids=["zero", "negative", "two_values", "not_diagonal", "three_axes",
                              "one_by_one_matrix", "one_by_three_matrix"])
def test_a_known_inertia_that_is_not_a_positive_diagonal_is_refused(bad, params):
    """Refused with the value given: a matrix must be (3, 3), so a 1 x 1 or 1 x 3 one is not
    read as a scalar or as three values."""
    from delta_pin import ParameterError
    from delta_pin.robot.urdf_writer import urdf_text

    with pytest.raises(ParameterError, match=r"(?s)known_inertia=.*(0\.004|1\.).* is invalid.*"
                                             r"positive scalar, 3 values or "
                                             r"a \(3, 3\) diagonal matrix"):
        DeltaModel(urdf_text(params), known_inertia=bad)


def test_a_known_inertia_given_in_integers_is_kept_in_floats(params):
    from delta_pin.robot.urdf_writer import urdf_text

    model = DeltaModel(urdf_text(params), known_inertia=(1, 2, 3))
    assert model.known_inertia.dtype == np.float64
    np.testing.assert_array_equal(np.diag(model.known_inertia), [1.0, 2.0, 3.0])


def test_the_velocity_map_takes_the_given_configuration_and_names_a_singular_block(distributed):
    """velocity_map(theta, q) takes the closure Jacobian at the q given. Off the closures its
    passive rows are -J_p^-1 J_a of a central-difference Jacobian of the closure residual at
    that q (every joint has one dof, so dq = v dt). An elbow swung by 90 degrees puts its
    rod on its hinge axis, so the hinge moves nothing: the passive block is singular, and
    the error names theta, the condition number and the bound."""
    from delta_pin.robot.kinematics import SINGULARITY_CONDITION_BOUND

    theta = np.array([0.1, 0.2, -0.1])
    q = distributed.solve_configuration(theta).copy()
    q[distributed.idx_pas[0]] += 0.05  # elbow 1's hinge: off the closures
    step = 1e-6
    jac = np.column_stack([
        (distributed._closure_residual(q + step * e) - distributed._closure_residual(q - step * e))
        / (2 * step) for e in np.eye(distributed.model.nq)])
    expected = -np.linalg.solve(jac[:, distributed.idx_pas], jac[:, distributed.idx_act])
    s = distributed.velocity_map(theta, q)
    np.testing.assert_allclose(s[distributed.idx_pas], expected, atol=1e-8)
    assert np.max(np.abs(s - distributed.velocity_map(theta))) > 1e-3  # not at the solved q
    locked = distributed.solve_configuration(theta).copy()
    locked[distributed.idx_pas[1]] = np.pi / 2  # elbow 1's swing
    with pytest.raises(SingularConfigurationError, match=r"passive closure block") as info:
        distributed.velocity_map(theta, locked)
    assert info.value.theta == tuple(theta)
    assert info.value.bound == SINGULARITY_CONDITION_BOUND
    assert info.value.condition_number > 1e12


def test_a_warm_start_on_another_branch_falls_back_to_the_cold_solve(params):
    """The warm start is the last solution when theta is near the last one. If Newton from
    there lands on another assembly (here the last solution's elbow hinges turned by pi,
    which Newton closes with the rods flipped), the branch check refuses it and the cold
    solve from the reference assembly gives the right configuration."""
    model = DeltaModel.from_parameters(params)  # its own: the test rewrites its warm start
    theta = np.array([0.1, 0.2, -0.1])
    expected = model.solve_configuration(theta).copy()
    flipped = expected.copy()
    flipped[model.idx_pas[[0, 2, 4]]] += math.pi  # the three elbow hinges
    with pytest.raises(AssemblyError, match="left the assembly branch"):
        model._checked_branch(theta, model._newton(theta, flipped))
    model._q_last, model._theta_last = flipped, theta.copy()
    np.testing.assert_allclose(model.solve_configuration(theta), expected, rtol=0, atol=1e-12)


def test_newton_names_a_stall_and_a_singular_guess(params):
    """Newton from a wild guess (passive angles drawn in +-3 rad) that does not close the
    loops in its iterations names the residual it stalled at, and the warm start that
    stalls falls back to the cold solve; a guess at a singular passive block (elbow 1 swung
    by 90 degrees) is named with its theta."""
    from delta_pin.robot.kinematics import SINGULARITY_CONDITION_BOUND

    model = DeltaModel.from_parameters(params)  # its own: the test rewrites its warm start
    theta = np.array([0.1, 0.2, -0.1])
    expected = model.solve_configuration(theta).copy()
    rng = np.random.default_rng(0)
    for _ in range(20):
        wild = expected.copy()
        wild[model.idx_pas] = rng.uniform(-3.0, 3.0, len(model.idx_pas))
        try:
            model._newton(theta, wild)
        except AssemblyError as exc:
            assert re.search(r"stalled at \d", str(exc)), str(exc)
            break
    else:
        pytest.fail("no wild guess stalled")
    model._q_last, model._theta_last = wild, theta.copy()
    np.testing.assert_allclose(model.solve_configuration(theta), expected, rtol=0, atol=1e-12)
    locked = expected.copy()
    locked[model.idx_pas[1]] = math.pi / 2
    with pytest.raises(SingularConfigurationError) as info:
        model._newton(theta, locked)
    assert info.value.theta == tuple(theta) and info.value.bound == SINGULARITY_CONDITION_BOUND


def test_a_tree_with_one_massless_degree_of_freedom_is_not_regular():
    """Arm 1's rod a point mass on its elbow hinge's axis (0.05 m along it, no rotational
    inertia): the hinge then moves no mass, so the tree's mass matrix has exactly one zero
    eigenvalue (the next is 1e-4 kg m^2) and the tree cannot be a constraintDynamics plant."""
    from delta_pin.robot.model import tree_is_regular
    from delta_pin.robot.urdf_writer import urdf_text

    old = ('<link name="lower_arm_1">\n    <inertial>\n      <origin xyz="0 0 -0.2175" '
           'rpy="0 0 0"/>\n      <mass value="0.055"/>\n      <inertia ixx="0.00086728125" '
           'ixy="0" ixz="0" iyy="0.00086728125" iyz="0" izz="0"/>')
    new = ('<link name="lower_arm_1">\n    <inertial>\n      <origin xyz="0 0.05 0" '
           'rpy="0 0 0"/>\n      <mass value="0.055"/>\n      <inertia ixx="0" ixy="0" '
           'ixz="0" iyy="0" iyz="0" izz="0"/>')
    text = urdf_text()
    assert old in text
    model = DeltaModel(text.replace(old, new))
    mass = pin.crba(model.model, model.data, model.full_state(np.zeros(3)).q)
    eig = np.linalg.eigvalsh(mass)
    assert abs(eig[0]) < 1e-15 and eig[1] > 1e-5
    assert not tree_is_regular(model)
    assert tree_is_regular(DeltaModel(text))
