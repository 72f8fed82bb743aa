import io
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from delta_pin import DeltaModel, DeltaParameters, ModelError
from delta_pin.robot.urdf_extensions import read_urdf_extensions
from delta_pin.robot.urdf_writer import URDF_FILE_NAMES, stale_urdfs, urdf_text

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"


def test_committed_urdfs_match_the_generator():
    assert stale_urdfs(URDF_DIR) == [], "run `delta-pin urdf` and commit the result"


def test_check_detects_a_stale_file(tmp_path):
    for mass_model, name in URDF_FILE_NAMES.items():
        (tmp_path / name).write_text(urdf_text(mass_model=mass_model))
    assert stale_urdfs(tmp_path) == []
    (tmp_path / "delta.urdf").write_text(urdf_text().replace("0.196", "0.197"))
    assert stale_urdfs(tmp_path) == [tmp_path / "delta.urdf"]


@pytest.mark.parametrize("name", sorted(URDF_FILE_NAMES.values()))
def test_urdf_loads_in_pinocchio_and_yourdfpy(name):
    path = URDF_DIR / name
    model = pin.buildModelFromUrdf(str(path))
    assert (model.nq, model.nv) == (12, 12)
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    assert robot.validate()
    ext = read_urdf_extensions(path.read_text())
    assert [a.joint for a in ext.actuators] == ["motor_1", "motor_2", "motor_3"]
    assert len(ext.closures) == 3


def test_lumped_model_has_massless_rods_and_heavier_elbows():
    dist = pin.buildModelFromXML(urdf_text(mass_model="distributed"))
    lump = pin.buildModelFromXML(urdf_text(mass_model="lumped"))
    rod = dist.getJointId("elbow_1_swing")
    assert dist.inertias[rod].mass == pytest.approx(0.055)
    assert lump.inertias[lump.getJointId("elbow_1_swing")].mass == 0.0
    assert sum(i.mass for i in dist.inertias) == pytest.approx(sum(i.mass for i in lump.inertias))


def test_from_urdf_on_committed_file_equals_from_parameters(distributed, sample_states):
    loaded = DeltaModel.from_urdf(URDF_DIR / "delta.urdf")
    assert loaded.known_inertia == pytest.approx(distributed.known_inertia, rel=1e-14)
    theta, w, _ = sample_states[0]
    for a, b in zip(loaded.dynamics(theta, w), distributed.dynamics(theta, w), strict=True):
        assert abs(a - b).max() == pytest.approx(0.0, abs=1e-14)


def _bad(text, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    return path


def test_loop_joint_with_missing_link(tmp_path):
    text = urdf_text().replace('<link1 link="lower_arm_2"', '<link1 link="forearm_2"')
    with pytest.raises(ModelError, match='platform_ball_2.*forearm_2'):
        DeltaModel.from_urdf(_bad(text, tmp_path))


def test_urdf_without_closures(tmp_path):
    import re

    text = re.sub(r"<loop_joint.*?</loop_joint>\n", "", urdf_text(), flags=re.S)
    with pytest.raises(ModelError, match="loop_joint"):
        DeltaModel.from_urdf(_bad(text, tmp_path))


def test_urdf_without_transmissions(tmp_path):
    import re

    text = re.sub(r"<transmission.*?</transmission>\n", "", urdf_text(), flags=re.S)
    with pytest.raises(ModelError, match="transmission"):
        DeltaModel.from_urdf(_bad(text, tmp_path))


@pytest.mark.parametrize("mass", ["0", "-0.19"])
def test_urdf_with_non_positive_mass(tmp_path, mass):
    text = urdf_text().replace('<mass value="0.196"/>', f'<mass value="{mass}"/>')
    with pytest.raises(ModelError, match='link name="platform".*mass'):
        DeltaModel.from_urdf(_bad(text, tmp_path))


def test_transmission_naming_missing_joint(tmp_path):
    text = urdf_text().replace('<joint name="motor_3">\n      <hardware',
                               '<joint name="motor_9">\n      <hardware')
    with pytest.raises(ModelError, match="motor_9"):
        DeltaModel.from_urdf(_bad(text, tmp_path))


def test_missing_file():
    with pytest.raises(ModelError, match="no such URDF"):
        DeltaModel.from_urdf("does/not/exist.urdf")


def test_yourdfpy_reads_generated_text():
    robot = yourdfpy.URDF.load(io.StringIO(urdf_text(mass_model="lumped")),
                               load_meshes=False, build_scene_graph=True)
    assert "platform" in robot.link_map


@pytest.mark.parametrize("mass_model", ["distributed", "lumped"])
def test_the_known_inertia_read_off_a_urdf_is_the_papers_formula(mass_model):
    """I read from the URDF's inertias (the upper arm's about the motor axis, the armature,
    the lower arm's mass at L_a) against Section 2's k_m^2 I_m + L_a^2 (m_a/3 + m_e + 2/3 m_b)
    on parameters unlike Table II's, every term changed."""
    params = DeltaParameters(upper_arm_mass=0.31, elbow_mass=0.07, lower_arm_mass=0.09,
                             motor_inertia=0.5, gear_ratio=0.02, upper_arm_length=0.27)
    read = DeltaModel(urdf_text(params, mass_model))  # no known inertia given: read it
    la = 0.27
    expected = 0.02**2 * 0.5 + la**2 * (0.31 / 3 + 0.07 + 2 / 3 * 0.09)
    np.testing.assert_allclose(np.diag(read.known_inertia), expected, rtol=1e-12)


def test_an_actuated_joint_that_is_not_revolute_is_refused_by_name():
    text = (URDF_DIR / "delta.urdf").read_text().replace(
        '<joint name="motor_2" type="revolute">', '<joint name="motor_2" type="prismatic">')
    with pytest.raises(ModelError, match=r'motor_2.*JointModelP.*not a revolute'):
        DeltaModel(text)


def test_from_urdf_names_a_missing_file_and_passes_its_options_on(tmp_path):
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(ModelError, match=rf"{missing}.*no such URDF file"):
        DeltaModel.from_urdf(missing)
    loaded = DeltaModel.from_urdf(URDF_DIR / "delta.urdf", known_inertia=0.5)
    assert np.diag(loaded.known_inertia).tolist() == [0.5, 0.5, 0.5]
    assert loaded.source == str(URDF_DIR / "delta.urdf")


_MOTOR_1 = '<joint name="motor_1" type="revolute">'
_SHOULDER_1 = '<origin xyz="0.1 0 0" rpy="0 0 0"/>'  # motor_1's origin, the first such line
_ELBOW_2 = '<child link="elbow_cross_2"/>\n    <origin xyz="0.18 0 0"'


@pytest.mark.parametrize("old, new, match", [
    (_MOTOR_1, _MOTOR_1.replace("revolute", "floating"),
     r'<joint name="motor_1">: has nq = 7 and nv = 6; only joints with nq = nv = 1'),
    (_MOTOR_1, _MOTOR_1.replace("revolute", "revolutee"),
     r"URDF: Pinocchio could not parse it \(.*valid URDF"),
    (_SHOULDER_1, _SHOULDER_1.replace("0.1 0 0", "0.1 0 0.01"),  # shoulder above the base
     r'<joint name="motor_1">: at zero the upper arm must be horizontal and radial'),
    (_SHOULDER_1, _SHOULDER_1.replace('rpy="0 0 0"', 'rpy="0 0 0.1"'),  # arm turned aside
     r'<joint name="motor_1">: at zero the upper arm must be horizontal and radial'),
    # shoulder 1 cm up and the arm pointing straight away from the base's centre: radial,
    # but not horizontal (pitched by atan(0.01 / 0.1))
    (_SHOULDER_1, '<origin xyz="0.1 0 0.01" rpy="0 -0.09966865249116204 0"/>',
     r'<joint name="motor_1">: at zero the upper arm must be horizontal and radial'),
    (_ELBOW_2, _ELBOW_2.replace("0.18", "0.19"),
     r"URDF: arms differ in L_a: \[0\.18.*, 0\.18.*9.*, 0\.18.*\]"),
], ids=["floating_motor", "unknown_joint_type", "shoulder_above_base", "arm_turned_aside",
        "shoulder_above_base_arm_radial", "one_upper_arm_longer"])
def test_a_urdf_that_is_no_delta_is_refused_with_the_element_named(old, new, match):
    text = urdf_text()
    assert text.count(old) >= 1
    with pytest.raises(ModelError, match=match):
        DeltaModel(text.replace(old, new, 1))


def _first_removed(tag):
    import re

    return re.sub(rf"<{tag}.*?</{tag}>\n", "", urdf_text(), count=1, flags=re.S)


_FIXED_MOUNT = ('<link name="world"/>\n  <joint name="mount" type="fixed"><parent link="world"/>'
                '<child link="base_link"/></joint>\n  <link name="base_link">')


@pytest.mark.parametrize("text, match", [
    (urdf_text().replace(_MOTOR_1, _MOTOR_1.replace("revolute", "continuous")),  # nq 2, nv 1
     r'<joint name="motor_1">: has nq = 2 and nv = 1; only joints with nq = nv = 1 are '
     r'supported \(revolute or prismatic with limits, not continuous'),
    (_first_removed("transmission"), r"URDF: declares 2 transmissions, a Delta has 3"),
    (_first_removed("loop_joint"), r"URDF: 2 spherical closures give 6 equations for 9 "
                                   r"passive joints; the passive block must be square"),
    (urdf_text().replace('<link2 link="platform" xyz="-0.027500000000000024',
                         '<link2 link="lower_arm_2" xyz="-0.027500000000000024'),
     r"<loop_joint> link2: names \['lower_arm_2', 'platform'\]; all closures must end on "
     r"one platform link"),
    (urdf_text().replace('<link name="base_link">', _FIXED_MOUNT, 1).replace(
        '<joint name="motor_3">\n      <hardware', '<joint name="mount">\n      <hardware'),
     r'<transmission> joint "mount": is not a movable joint of the tree'),
], ids=["continuous_motor", "two_transmissions", "two_closures", "closure_on_a_rod",
        "transmission_on_a_fixed_joint"])
def test_a_tree_that_is_no_delta_is_refused_with_the_reason(text, match):
    assert text != urdf_text()
    with pytest.raises(ModelError, match=match):
        DeltaModel(text)


def test_a_delta_mounted_turned_reads_its_arm_azimuths_off_the_tree(sample_states):
    """The same robot under a fixed mount turned 90 degrees about z: its arms stand at 90,
    210 and 330 degrees, and the closed-form kinematics built from what the tree says
    follows the tree's own platform, which is the unturned robot's turned by 90 degrees."""
    mount = ('<link name="world"/>\n  <joint name="mount" type="fixed"><parent link="world"/>'
             '<child link="base_link"/><origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>'
             '</joint>\n  <link name="base_link">')
    upright = DeltaModel(urdf_text())
    turned = DeltaModel(urdf_text().replace('<link name="base_link">', mount, 1))
    np.testing.assert_allclose(np.degrees(turned.geometry.arm_angles), [90.0, 210.0, 330.0],
                               atol=1e-12)
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for theta, _, _ in sample_states[:5]:
        tree = turned.full_state(theta).platform_position
        np.testing.assert_allclose(turned.forward_kinematics(theta), tree, atol=1e-12)
        np.testing.assert_allclose(tree, quarter @ upright.forward_kinematics(theta),
                                   atol=1e-12)


def test_a_motor_whose_axis_is_written_along_x_is_the_same_robot():
    """Motor 1's joint frame turned 90 degrees about z with its axis written (1, 0, 0), and
    a fixed joint turning the upper arm back: the same axis in the world, so the same
    robot. Pinocchio makes it an RX joint (motion subspace (0, 0, 0, 1, 0, 0)) where the
    others are RY: the known inertia, the platform and M(theta) are the original's."""
    half_pi = 1.5707963267948966
    text = urdf_text()
    old = ('<joint name="motor_1" type="revolute">\n    <parent link="base_link"/>\n'
           '    <child link="upper_arm_1"/>\n    <origin xyz="0.1 0 0" rpy="0 0 0"/>\n'
           '    <axis xyz="0 1.0 0"/>')
    new = (f'<joint name="motor_1" type="revolute">\n    <parent link="base_link"/>\n'
           f'    <child link="rotor_1"/>\n    <origin xyz="0.1 0 0" rpy="0 0 {half_pi}"/>\n'
           f'    <axis xyz="1.0 0 0"/>')
    assert old in text
    back = (f'<link name="rotor_1"/>\n  <joint name="rotor_1_back" type="fixed">'
            f'<parent link="rotor_1"/><child link="upper_arm_1"/>'
            f'<origin xyz="0 0 0" rpy="0 0 {-half_pi}"/></joint>\n  <link name="upper_arm_1">')
    turned = DeltaModel(text.replace(old, new).replace('<link name="upper_arm_1">', back, 1))
    upright = DeltaModel(text)
    jid = turned.model.getJointId("motor_1")
    assert turned.model.joints[jid].shortname() == "JointModelRX"
    assert turned._paper_known_inertia() == pytest.approx(upright._paper_known_inertia(),
                                                          rel=1e-12)
    theta = np.array([0.3, -0.2, 0.1])
    np.testing.assert_allclose(turned.full_state(theta).platform_position,
                               upright.full_state(theta).platform_position, atol=1e-12)
    np.testing.assert_allclose(turned.dynamics(theta, np.zeros(3))[0],
                               upright.dynamics(theta, np.zeros(3))[0], rtol=1e-10, atol=1e-12)


def test_a_motor_with_no_elbow_joint_is_named():
    """Arm 1's elbow joints fixed (its rod welded to the upper arm) and a two-joint pendulum
    hung from the base instead, so the passive count still matches the closures: the
    geometry then finds no joint after motor_1 and says so."""
    text = urdf_text()
    for joint in ("elbow_1_hinge", "elbow_1_swing"):
        old = f'<joint name="{joint}" type="revolute">'
        assert old in text
        text = text.replace(old, f'<joint name="{joint}" type="fixed">')
    pendulum = (
        '<joint name="swing_a" type="revolute"><parent link="base_link"/>'
        '<child link="bob_a"/><origin xyz="0 0 -0.05" rpy="0 0 0"/><axis xyz="1 0 0"/>'
        '<limit lower="-1" upper="1" effort="0" velocity="1"/></joint>\n  <link name="bob_a">'
        '<inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" '
        'iyz="0" izz="1e-6"/></inertial></link>\n  <joint name="swing_b" type="revolute">'
        '<parent link="bob_a"/><child link="bob_b"/><origin xyz="0 0 -0.05" rpy="0 0 0"/>'
        '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="0" velocity="1"/></joint>\n'
        '  <link name="bob_b"><inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" '
        'ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>\n  ')
    text = text.replace('<joint name="motor_1" type="revolute">',
                        pendulum + '<joint name="motor_1" type="revolute">', 1)
    with pytest.raises(ModelError, match=r'^<joint name="motor_1">: has no child joint '
                                         r'\(no elbow\)'):
        DeltaModel(text)


def test_joints_named_like_links_leave_the_robot_unchanged():
    """URDF joints and links have separate names, and Pinocchio makes a JOINT frame and a
    BODY frame of each. Arm 1's elbow hinge renamed "platform" and its swing "lower_arm_2"
    (their JOINT frames come before the BODY frames of those links): the platform and the
    closures are still read off the links, so the robot is the same; and each closure's
    point frame hangs off its link's BODY frame."""
    text = urdf_text()
    renamed = (text.replace('name="elbow_1_hinge"', 'name="platform"')
               .replace('name="elbow_1_swing"', 'name="lower_arm_2"'))
    model, upright = DeltaModel(renamed), DeltaModel(text)
    kinds = [(f.name, f.type) for f in model.model.frames if f.name == "lower_arm_2"]
    assert kinds == [("lower_arm_2", pin.FrameType.JOINT), ("lower_arm_2", pin.FrameType.BODY)]
    theta = np.array([0.3, -0.2, 0.1])
    np.testing.assert_allclose(model.full_state(theta).platform_position,
                               upright.full_state(theta).platform_position, atol=1e-12)
    np.testing.assert_allclose(model.dynamics(theta, np.zeros(3))[0],
                               upright.dynamics(theta, np.zeros(3))[0], rtol=1e-10, atol=1e-12)
    frames = model.model.frames
    assert frames[model.platform_frame].type == pin.FrameType.BODY
    for closure, spec in zip(model.closures, model.extensions.closures, strict=True):
        for frame, link in ((closure.frame1, spec.link1), (closure.frame2, spec.link2)):
            parent = frames[frames[frame].parentFrame]
            assert (parent.name, parent.type) == (link, pin.FrameType.BODY)


def test_arms_may_differ_by_a_part_in_1e9_of_their_length_and_no_more():
    """The arms' lengths agree to 1e-9 of the largest: arm 2's upper arm 5e-10 longer
    (relative) loads, 2e-9 longer is refused with its lengths."""
    text = urdf_text()
    old = _ELBOW_2
    assert old in text
    for factor, refused in ((1 + 5e-10, False), (1 + 2e-9, True)):
        new = old.replace("0.18", repr(0.18 * factor))
        if refused:
            with pytest.raises(ModelError, match=r"arms differ in L_a"):
                DeltaModel(text.replace(old, new))
        else:
            assert DeltaModel(text.replace(old, new)).geometry.upper_arm_length == \
                pytest.approx(0.18, rel=1e-9)
