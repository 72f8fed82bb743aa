import math

import numpy as np
import pytest

from delta_pin import (
    AssemblyError,
    DeltaGeometry,
    NonFiniteError,
    ParameterError,
    SingularConfigurationError,
    UnreachableError,
)
from delta_pin.robot.kinematics import SINGULARITY_CONDITION_BOUND
from delta_pin.robot.model import DeltaModel
from delta_pin.trajectories import Circle, joint_reference

ROUND_TRIP_RAD = 1e-12
FD_STEP = 1e-6
FD_REL = 1e-7
REFERENCE_Z_M = 5e-5  # docs/conventions.md quotes the reference height to 4 digits


@pytest.fixture(scope="module")
def geom(params):
    return DeltaGeometry.from_parameters(params)


def test_reference_pose(geom):
    p = geom.forward_kinematics(np.zeros(3))
    np.testing.assert_allclose(p, [0.0, 0.0, -0.3723], atol=REFERENCE_Z_M)
    # Independent: sqrt(Lb^2 - (f + La - e)^2).
    assert p[2] == pytest.approx(-math.sqrt(0.435**2 - (0.1 + 0.18 - 0.055) ** 2), abs=1e-15)


def test_elbows_follow_the_convention(geom):
    theta = np.array([0.3, 0.0, 0.0])
    e1 = geom.elbows(theta)[0]
    np.testing.assert_allclose(e1, [0.1 + 0.18 * math.cos(0.3), 0.0, -0.18 * math.sin(0.3)])


def test_ik_fk_round_trip(geom, sample_states):
    for theta, _, _ in sample_states:
        p = geom.forward_kinematics(theta)
        np.testing.assert_allclose(geom.inverse_kinematics(p), theta, atol=ROUND_TRIP_RAD)
        d = np.linalg.norm(geom.platform_joints(p) - geom.elbows(theta), axis=1)
        np.testing.assert_allclose(d, 0.435, atol=1e-14)


def test_jacobian_and_drift_against_finite_differences(geom, sample_states):
    for theta, w, _ in sample_states[:10]:
        jac = geom.jacobian(theta)
        fd = np.column_stack([(geom.forward_kinematics(theta + FD_STEP * e)
                               - geom.forward_kinematics(theta - FD_STEP * e)) / (2 * FD_STEP)
                              for e in np.eye(3)])
        np.testing.assert_allclose(jac, fd, rtol=0, atol=FD_REL * abs(jac).max())
        drift = geom.jacobian_drift(theta, w)
        fd_drift = (geom.jacobian(theta + FD_STEP * w) @ w
                    - geom.jacobian(theta - FD_STEP * w) @ w) / (2 * FD_STEP)
        np.testing.assert_allclose(drift, fd_drift, rtol=0, atol=FD_REL * abs(drift).max())


def test_unreachable_point_names_point_and_arm(geom):
    with pytest.raises(UnreachableError) as info:
        geom.inverse_kinematics(np.array([0.5, 0.0, -0.3]))
    assert info.value.arm in (1, 2, 3)
    assert "0.5" in str(info.value) and f"arm {info.value.arm}" in str(info.value)
    with pytest.raises(UnreachableError, match="arm"):
        geom.inverse_kinematics(np.array([0.0, 0.0, -2.0]))


def test_fk_refuses_angles_that_do_not_assemble():
    # Elbow centres (shifted by e) on a circle of radius 0.225 m cannot meet with L_b = 0.2 m.
    short = DeltaGeometry(0.1, 0.055, 0.18, 0.2)
    with pytest.raises(AssemblyError, match=r"theta=\(0, 0, 0\) rad cannot be assembled: the "
                                            "lower arms cannot all reach one platform"):
        short.forward_kinematics(np.zeros(3))


def test_fk_refuses_an_assembly_above_the_base():
    """Arms straight up (-pi/2) with lower arms of 0.1 m: the platform hangs
    sqrt(0.1^2 - (f - e)^2) = 0.089 m below elbows 0.18 m up, so both assemblies are above
    the base."""
    short = DeltaGeometry(0.1, 0.055, 0.18, 0.1)
    with pytest.raises(AssemblyError, match=r"theta=\(-1\.5708, -1\.5708, -1\.5708\) rad "
                                            "cannot be assembled: the only assembly has the "
                                            "platform above the base"):
        short.forward_kinematics(np.full(3, -math.pi / 2))


def test_serial_singularity_is_refused(geom):
    # Folded arm: lower arm collinear with the upper arm, cos t = (e - f) / (La - Lb).
    t = -math.acos((0.055 - 0.1) / (0.18 - 0.435))
    theta = np.full(3, t)
    geom.forward_kinematics(theta)  # it assembles...
    with pytest.raises(SingularConfigurationError, match="serial"):
        geom.jacobian(theta)  # ... but J is not invertible there
    with pytest.raises(SingularConfigurationError):
        geom.jacobian(theta + 1e-10)
    with pytest.raises(SingularConfigurationError, match="serial"):
        geom.check_conditioning(theta)  # the simulator's guard: the same test, no solve
    geom.check_conditioning(np.full(3, 0.3))  # a regular pose passes


def test_non_finite_angles_are_refused(geom):
    """NaN or infinite angles are named with their values; finite angles whose float sum
    overflows (the guard's fast path) are not mistaken for them."""
    for bad in ([0.0, np.nan, 0.0], [np.inf, 0.0, 0.0]):
        with pytest.raises(NonFiniteError) as info:
            geom.forward_kinematics(np.array(bad))
        assert info.value.quantity == "theta"
        assert str(info.value) == f"theta is not finite for theta={np.array(bad)}"
    from delta_pin.robot.kinematics import _check_theta

    huge = [1e308, 1e308, -1e308]
    assert not math.isfinite(sum(huge))
    assert _check_theta(huge).tolist() == huge


def test_the_shoulders_are_where_the_urdf_puts_the_motor_joints(distributed):
    """The geometry's actuated joint positions against the URDF's motor joint placements
    (as Pinocchio reads them, the generator's output, not the geometry's formula)."""
    model = distributed.model
    placed = np.array([model.jointPlacements[model.getJointId(f"motor_{i}")].translation
                       for i in (1, 2, 3)])
    np.testing.assert_allclose(distributed.geometry.shoulders(), placed, atol=1e-15)
    assert np.allclose(np.linalg.norm(placed, axis=1), distributed.geometry.base_radius)


@pytest.mark.parametrize(("field", "value"), [
    ("base_radius", 0.0), ("platform_radius", -0.055), ("upper_arm_length", math.inf),
    ("lower_arm_length", math.nan)])
def test_a_geometry_with_a_length_that_is_not_positive_and_finite_is_refused(field, value):
    from delta_pin import ParameterError

    lengths = {"base_radius": 0.1, "platform_radius": 0.055, "upper_arm_length": 0.18,
               "lower_arm_length": 0.435, field: value}
    with pytest.raises(ParameterError, match=rf"{field}.*{value}.*positive finite length in m"):
        DeltaGeometry(**lengths)


def test_the_closed_form_check_names_a_parallel_singularity(distributed):
    """A's rows are the lower arms d_i = B_i - E_i. With the platform point put at the
    elbows' height (theta equal on every arm, so the elbows share z = -L_a sin theta), every
    d_i is horizontal and A loses rank; 1e-10 m above it the condition number is about
    L_b / 1e-10 m, and the check refuses it as parallel, naming theta. The
    same theta at its assembled platform passes; there A, built here by hand from the
    elbows and the platform joints, has rows of length L_b and is far from the bound."""
    g = distributed.geometry
    theta = np.full(3, 0.3)
    alphas = np.array(g.arm_angles)
    u = np.stack([np.cos(alphas), np.sin(alphas), np.zeros(3)], axis=1)
    la, lb = g.upper_arm_length, g.lower_arm_length
    elbows = u * (g.base_radius + la * np.cos(theta))[:, None]
    elbows[:, 2] = -la * np.sin(theta)
    # 1e-10 m above the elbows, so that A is near singular but not exactly (cond ~ L_b / dz).
    level = np.array([0.0, 0.0, -la * math.sin(0.3) + 1e-10])
    with pytest.raises(SingularConfigurationError, match="parallel") as info:
        g.check_conditioning(theta, level)
    assert info.value.theta == tuple(theta)
    assert 1e9 < info.value.condition_number < 1e11
    exact = np.array([0.0, 0.0, g.elbows(theta)[0, 2]])  # A's z column exactly zero: inf
    with pytest.raises(SingularConfigurationError, match="parallel") as info:
        g.check_conditioning(theta, exact)
    assert info.value.condition_number == math.inf
    p = g.forward_kinematics(theta)
    g.check_conditioning(theta, p)  # regular
    a = p + g.platform_radius * u - elbows
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), lb, rtol=1e-12)
    s = np.linalg.svd(a, compute_uv=False)
    assert s[0] / s[-1] < 1e3  # far from the bound


def test_the_serial_check_is_la_lb_over_the_smallest_b_and_theta_is_named(geom):
    """Near the folded arm the serial condition number is L_a L_b / min |b_i|, b_i the lower
    arm d_i dotted with dE_i/dtheta_i, both built here by hand: a pose just past the bound
    is refused with that number, and one just inside it passes. A theta of the wrong shape
    is refused by name."""
    t = -math.acos((0.055 - 0.1) / (0.18 - 0.435))  # the folded arm (test above)
    la, lb = geom.upper_arm_length, geom.lower_arm_length
    alphas = np.array(geom.arm_angles)
    u = np.stack([np.cos(alphas), np.sin(alphas), np.zeros(3)], axis=1)

    def by_hand(theta):
        p = geom.forward_kinematics(theta)
        elbows = u * (geom.base_radius + la * np.cos(theta))[:, None]
        elbows[:, 2] = -la * np.sin(theta)
        d = p + geom.platform_radius * u - elbows
        de = u * (-la * np.sin(theta))[:, None]
        de[:, 2] = -la * np.cos(theta)
        return la * lb / np.min(np.abs(np.sum(d * de, axis=1)))

    # b is linear in the distance from the fold: find the offsets at 2e8 and 5e7.
    slope = by_hand(np.full(3, t + 1e-6)) * 1e-6
    past, inside = np.full(3, t + slope / 2e8), np.full(3, t + slope / 5e7)
    expected = by_hand(past)
    assert 1.5e8 < expected < 2.5e8 and by_hand(inside) < 1e8
    with pytest.raises(SingularConfigurationError, match="serial") as info:
        geom.check_conditioning(past)
    assert info.value.condition_number == pytest.approx(expected, rel=1e-6)
    geom.check_conditioning(inside)
    with pytest.raises(ParameterError, match=r"^theta=array\(\[0\., 0\.\]\) is invalid"):
        geom.check_conditioning(np.zeros(2))


def test_the_conditioning_screen_passes_only_matrices_the_singular_values_pass():
    """The screen passes A when ||A||_F^3 < bound |det A|. With s1 >= s2 >= s3,
    |det| = s1 s2 s3 and s1^2 + s2^2 <= ||A||_F^2 <= 3 s1^2, so
        (3^1.5 / 2) cond <= ||A||_F^3 / |det| <= 3^1.5 cond s1 / s2
    (the left from min over x = s2/s1 of (1 + x^2)^1.5 / x). Hence (sound) a matrix it
    passes has cond < bound / 2.598, and (useful) one with 3^1.5 cond s1 / s2 < bound is
    passed without the singular values. Checked against numpy's singular values over
    matrices from well to badly conditioned and of any scale (the answer is scale-free, as
    cond is), and at the Delta's A on the paper's circle, which it passes (so the guard's
    SVD is not run)."""
    from delta_pin.robot.kinematics import _surely_conditioned

    rng = np.random.default_rng(3)
    passed = 0
    for exponent in np.linspace(0, 9, 200):
        u, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        w, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        a = u @ np.diag([1.0, 10 ** (-exponent / 3), 10 ** -exponent]) @ w * rng.uniform(0.1, 10)
        s = np.linalg.svd(a, compute_uv=False)
        cond = s[0] / s[-1]
        verdict = _surely_conditioned(a.tolist())
        if verdict:
            passed += 1
            assert cond < SINGULARITY_CONDITION_BOUND / (3 ** 1.5 / 2), exponent
        else:
            assert 3 ** 1.5 * cond * s[0] / s[1] >= SINGULARITY_CONDITION_BOUND, exponent
        for scale in (1e-3, 1e3):
            assert _surely_conditioned((scale * a).tolist()) == verdict, (exponent, scale)
    assert 100 < passed < 200
    # diag(1, 1, e): ||A||_F^3 / |det| = 2^1.5 / e, so it passes for e > 2.83e-8 (cond < 3.5e7)
    assert _surely_conditioned(np.diag([1.0, 1.0, 2.9e-8]).tolist())
    assert not _surely_conditioned(np.diag([1.0, 1.0, 2.8e-8]).tolist())
    assert not _surely_conditioned([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 0.0]])
    g = DeltaModel.from_parameters().geometry
    for theta in joint_reference(Circle(), g, np.linspace(0.0, 2.0, 9)).theta:
        d, _ = g._velocity_matrices(theta, g.forward_kinematics(theta))
        assert _surely_conditioned(d.tolist())


@pytest.mark.parametrize("call, name, what", [
    (lambda g, bad: g.elbows(bad), "theta", "three angles in rad"),
    (lambda g, bad: g.platform_joints(bad), "p", "three coordinates in m"),
    (lambda g, bad: g.inverse_kinematics(bad), "p", "three coordinates in m (the platform "
                                                    "centre)"),
    (lambda g, bad: g.forward_kinematics(bad), "theta", "three angles in rad"),
    (lambda g, bad: g.jacobian(np.zeros(3), bad), "p", "three coordinates in m"),
    (lambda g, bad: g.jacobian_drift(np.zeros(3), bad), "theta_dot", "three rates in rad/s"),
])
@pytest.mark.parametrize("bad", [["a", "b", "c"], [0.1, 0.2], [[0.0] * 3] * 2, {"x": 1}])
def test_every_vector_the_geometry_takes_is_three_numbers_or_named(call, name, what, bad):
    """Angles, rates and points that are not three numbers (words, two values, a matrix,
    a mapping) are refused with a ParameterError naming the argument, the value given and
    what was wanted, never a numpy error from deep inside."""
    g = DeltaModel.from_parameters().geometry
    with pytest.raises(ParameterError) as info:
        call(g, bad)
    message = str(info.value)
    assert message.startswith(f"{name}={bad!r} is invalid"), message
    assert message.endswith(f"expected {what}"), message


def _reaches(g, p, i):
    """Whether arm i reaches p, from the geometry of its elbow circle: with (x, y, z) the
    point in the arm's frame (shifted by e - f), the elbow runs on a circle of radius L_a in
    the x-z plane, so its distance to the point runs between
    sqrt((rho - L_a)^2 + y^2) and sqrt((rho + L_a)^2 + y^2), rho = hypot(x, z)."""
    x, y, z = g.rotations[i].T @ p + (g.platform_radius - g.base_radius, 0.0, 0.0)
    rho, la, lb = math.hypot(x, z), g.upper_arm_length, g.lower_arm_length
    return (rho - la) ** 2 + y * y <= lb * lb <= (rho + la) ** 2 + y * y


def test_an_unreachable_point_names_the_first_arm_whose_circle_cannot_reach_it(geom):
    """Points around the workspace's edge: inverse kinematics refuses exactly those some
    arm cannot reach, by the elbow circle's distance range, and names the first such arm
    and the reason."""
    rng = np.random.default_rng(11)
    refused = 0
    for p in rng.uniform([-0.5, -0.5, -0.8], [0.5, 0.5, 0.1], size=(300, 3)):
        failing = [i + 1 for i in range(3) if not _reaches(geom, p, i)]
        if not failing:
            theta = geom.inverse_kinematics(p)
            assert np.all(np.abs(theta) <= math.pi)
            continue
        refused += 1
        with pytest.raises(UnreachableError, match="the lower arm cannot span the distance"
                           ) as info:
            geom.inverse_kinematics(p)
        assert info.value.arm == failing[0], p
        assert info.value.point == tuple(p)
    assert 50 < refused < 300


def test_a_point_on_an_arms_hinge_axis_is_named(geom):
    """On arm 1's hinge axis (x = z = 0 in its frame, at y = sqrt(L_b^2 - L_a^2)) every
    elbow position is L_b from the point: every angle reaches it, so none is returned,
    and the arm is named (it was once a division by zero in waiting)."""
    la, lb = geom.upper_arm_length, geom.lower_arm_length
    p = np.array([geom.base_radius - geom.platform_radius, math.sqrt(lb * lb - la * la), 0.0])
    assert geom.arm_angles[0] == 0.0
    with pytest.raises(UnreachableError, match="hinge axis, where every angle reaches it"
                       ) as info:
        geom.inverse_kinematics(p)
    assert info.value.arm == 1


def test_a_platform_position_that_is_not_finite_is_named(geom):
    for bad, shown in (([math.nan, 0.0, -0.3], r"array\(\[ nan,  0\. , -0\.3\]\)"),
                       ([0.0, math.inf, -0.3], r"array\(\[ 0\. ,  inf, -0\.3\]\)")):
        with pytest.raises(ParameterError, match=rf"^p={shown} is invalid.*finite platform "
                                                 "position in m"):
            geom.inverse_kinematics(np.array(bad))


def test_fk_refuses_elbow_centres_on_one_line(geom):
    """With cos t = (e - f) / L_a an arm's shifted elbow centre is on the z axis (its radial
    offset f + L_a cos t - e is zero); with all three there (t, t, -t: two coincide), the
    centres are collinear and the spheres meet in a circle, not two points."""
    f, e, la = geom.base_radius, geom.platform_radius, geom.upper_arm_length
    t = math.acos((e - f) / la)
    theta = np.array([t, t, -t])
    with pytest.raises(AssemblyError, match=r"theta=\(1\.82348, 1\.82348, -1\.82348\) rad "
                                            "cannot be assembled: the three elbow centres "
                                            "are collinear"):
        geom.forward_kinematics(theta)


def test_the_jacobian_and_its_drift_are_taken_at_the_platform_point_given(geom):
    """J = A^-1 B with A's rows d_i = B_i - E_i and B = diag(d_i . dE_i/dt_i), built here
    from the points at a platform position 1 mm off the assembled one: the point given is
    used as given (the simulator passes the one it has), and at the assembled one the
    result equals the one found from theta."""
    theta = np.array([0.2, 0.4, 0.3])
    p = geom.forward_kinematics(theta) + np.array([1e-3, 0.0, 0.0])
    d = geom.platform_joints(p) - geom.elbows(theta)
    la = geom.upper_arm_length
    de = np.stack([geom.rotations[i] @ [-la * math.sin(theta[i]), 0.0, -la * math.cos(theta[i])]
                   for i in range(3)])
    expected = np.linalg.solve(d, np.diag(np.einsum("ij,ij->i", d, de)))
    np.testing.assert_allclose(geom.jacobian(theta, p), expected, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(expected - geom.jacobian(theta))) > 1e-6
    w = np.array([0.5, -0.2, 0.1])
    exact = geom.forward_kinematics(theta)
    np.testing.assert_allclose(geom.jacobian_drift(theta, w, exact), geom.jacobian_drift(theta, w),
                               rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(geom.jacobian_drift(theta, w, p) - geom.jacobian_drift(theta, w))) > 1e-6


def test_the_parallel_check_refuses_a_condition_number_at_the_bound_exactly(geom):
    """The bound is exclusive: diag(1, 1, 1e-8) has singular values 1, 1, 1e-8 and a
    condition number of exactly 1e8 in floats, and is refused; 1.01e-8 passes (the screen
    leaves both to the singular values: ||A||_F^3 / |det| = 2^1.5 / 1e-8)."""
    scale = geom.upper_arm_length * geom.lower_arm_length
    b = np.full(3, scale)  # the serial check's best case, cond 1
    with pytest.raises(SingularConfigurationError, match="parallel") as info:
        geom._check_conditioning(np.zeros(3), np.diag([1.0, 1.0, 1e-8]), b)
    assert info.value.condition_number == SINGULARITY_CONDITION_BOUND
    geom._check_conditioning(np.zeros(3), np.diag([1.0, 1.0, 1.01e-8]), b)


def test_fk_takes_the_lower_of_the_two_assemblies_whichever_way_the_centres_turn(geom):
    """The spheres about the shifted elbow centres meet in two points mirrored in the
    centres' plane. Where the centres turn clockwise seen from above (arms swung past the
    axis, theta = (-3.1, -3.1, -0.62)) the plane's normal (c1 - c0) x (c2 - c0) points down,
    so the lower point is the one along +n: FK must still return the lower one. The mirror
    image across the plane, built here, is the other assembly."""
    for theta in (np.array([-3.1, -3.1, -0.62]), np.array([0.2, 0.4, 0.3])):
        p = geom.forward_kinematics(theta)
        c = geom.elbows(theta) - geom.rotations[:, :, 0] * geom.platform_radius
        lb = geom.lower_arm_length
        np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), lb, rtol=1e-12)
        n = np.cross(c[1] - c[0], c[2] - c[0])
        n /= np.linalg.norm(n)
        mirror = p - 2.0 * ((p - c[0]) @ n) * n
        np.testing.assert_allclose(np.linalg.norm(mirror - c, axis=1), lb, rtol=1e-12)
        assert p[2] < mirror[2] - 1e-3, (theta, p, mirror)
    assert np.cross(c[1] - c[0], c[2] - c[0])[2] > 0  # the usual turn, for contrast
    c0 = (geom.elbows(np.array([-3.1, -3.1, -0.62]))
          - geom.rotations[:, :, 0] * geom.platform_radius)
    assert np.cross(c0[1] - c0[0], c0[2] - c0[0])[2] < 0


def test_the_serial_check_refuses_a_condition_number_at_the_bound_exactly(geom):
    """L_a L_b / min |b_i| = 1e8 exactly (min |b_i| = L_a L_b / 1e8, whose quotient rounds
    back to 1e8) is refused: the bound is exclusive."""
    scale = geom.upper_arm_length * geom.lower_arm_length
    b = np.array([scale, -scale, scale / SINGULARITY_CONDITION_BOUND])
    assert scale / b[2] == SINGULARITY_CONDITION_BOUND
    with pytest.raises(SingularConfigurationError, match="serial") as info:
        geom._check_conditioning(np.zeros(3), np.eye(3), b)
    assert info.value.condition_number == SINGULARITY_CONDITION_BOUND
    geom._check_conditioning(np.zeros(3), np.eye(3), b * [1.0, 1.0, 1.01])
