"""Write the Delta's URDF, with its loop closures, from :class:`DeltaParameters`.

Two mass models share one kinematic description (docs/conventions.md):

``distributed`` (the ground truth)
    upper arm a uniform thin rod (m_a, L_a) plus the elbow point mass m_e; each
    parallelogram one equivalent uniform thin rod (m_b, L_b) on a universal joint at the
    elbow; the platform a translating body of mass m_p.
``lumped`` (the paper's Codourey model)
    lower arms massless; 2/3 m_b added at each elbow and 1/3 m_b of each lower arm (m_b in
    all) added to the platform.

In both, the rotor's k_m^2 I_m is written where Drake's URDF parser reads it, as
``<drake:rotor_inertia>`` and ``<drake:gear_ratio>`` inside the transmission's actuator, and
the three platform ball joints are ``<loop_joint type="spherical">`` elements (the RaiSim /
Isaac Sim extension that tree parsers ignore; see docs/pinocchio-notes.md).

The tree: motor_i (revolute about the arm's y) -> upper_arm_i -> elbow_i_hinge (about the
same y) -> elbow_cross_i -> elbow_i_swing (about x) -> lower_arm_i, whose tip at
(0, 0, -L_b) closes on the platform; the platform rides on three prismatic joints
(x, y, z), because the parallelograms keep it in pure translation.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..exceptions import ParameterError
from .parameters import ARM_ANGLES, DeltaParameters

MASS_MODELS = ("distributed", "lumped")

#: File names of the committed URDFs, per mass model, inside ``urdf/``.
URDF_FILE_NAMES = {"distributed": "delta.urdf", "lumped": "delta_lumped.urdf"}

_ROD_RADIUS = 0.006  # visual only [m]
_UPPER_ARM_RADIUS = 0.010  # visual only [m]


def _f(x: float) -> str:
    """Shortest round-trip text of a float, with -0 written as 0."""
    x = float(x)
    return "0" if x == 0.0 else repr(x)


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _inertial(mass: float, com: tuple[float, float, float],
              diag: tuple[float, float, float]) -> str:
    ixx, iyy, izz = diag
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_v(*com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
        f'izz="{_f(izz)}"/>\n'
        "    </inertial>\n"
    )


def _visual(geometry: str, xyz: tuple[float, float, float], rpy: tuple[float, float, float],
            material: str) -> str:
    return (
        "    <visual>\n"
        f'      <origin xyz="{_v(*xyz)}" rpy="{_v(*rpy)}"/>\n'
        f"      <geometry>{geometry}</geometry>\n"
        f'      <material name="{material}"/>\n'
        "    </visual>\n"
    )


def _cylinder(radius: float, length: float) -> str:
    return f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'


def _sphere(radius: float) -> str:
    return f'<sphere radius="{_f(radius)}"/>'


def _joint(name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
           rpy: tuple[float, float, float], axis: tuple[float, float, float],
           lower: float, upper: float, effort: float, velocity: float) -> str:
    return (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="{_v(*xyz)}" rpy="{_v(*rpy)}"/>\n'
        f'    <axis xyz="{_v(*axis)}"/>\n'
        f'    <limit lower="{_f(lower)}" upper="{_f(upper)}" effort="{_f(effort)}" '
        f'velocity="{_f(velocity)}"/>\n'
        "  </joint>\n"
    )


def _upper_arm_inertial(params: DeltaParameters, elbow_point_mass: float) -> str:
    """The upper arm along +x plus a point mass at the elbow, about their COM.

    The arm is the uniform rod (m_a, L_a) of Table II, or the arm of the given mass
    distribution (its centre of mass along the arm, its inertia about it); its inertia about
    its own axis is neglected (a thin arm).
    """
    la, ma = params.upper_arm_length, params.upper_arm_mass
    mass = ma + elbow_point_mass
    if params.uniform_arms:  # Table II's rod: the same floats as ever
        xc = (ma * la / 2.0 + elbow_point_mass * la) / mass
        transverse = (ma * la**2 / 12.0 + ma * (la / 2.0 - xc) ** 2
                      + elbow_point_mass * (la - xc) ** 2)
        return _inertial(mass, (xc, 0.0, 0.0), (0.0, transverse, transverse))
    ca = params.upper_arm_com_distance
    xc = (ma * ca + elbow_point_mass * la) / mass
    transverse = (params.upper_arm_central_inertia + ma * (ca - xc) ** 2
                  + elbow_point_mass * (la - xc) ** 2)
    return _inertial(mass, (xc, 0.0, 0.0), (0.0, transverse, transverse))


def urdf_text(params: DeltaParameters | None = None, mass_model: str = "distributed") -> str:
    """Return the URDF of the Delta for ``params`` and ``mass_model`` as text.

    Args:
        params: robot parameters; Table II when None.
        mass_model: ``"distributed"`` or ``"lumped"`` (see the module docstring).

    """
    params = params or DeltaParameters()
    if mass_model not in MASS_MODELS:
        raise ParameterError("mass_model", mass_model, f"one of {MASS_MODELS}")
    lumped = mass_model == "lumped"
    la, lb = params.upper_arm_length, params.lower_arm_length
    f, e = params.base_radius, params.platform_radius
    mb = params.lower_arm_mass
    elbow_mass = params.elbow_mass + (2.0 / 3.0 * mb if lumped else 0.0)
    platform_mass = params.moving_platform_mass + (mb if lumped else 0.0)
    reach = la + lb + f

    out = [
        '<?xml version="1.0"?>\n',
        f"<!-- Generated by delta_pin.robot.urdf_writer ({mass_model} mass model) from "
        "DeltaParameters; do not edit by hand:\n"
        "     regenerate with the command: delta-pin urdf. -->\n",
        f'<robot name="delta_{mass_model}" xmlns:drake="http://drake.mit.edu">\n',
        '  <material name="base_grey"><color rgba="0.55 0.55 0.6 1"/></material>\n',
        '  <material name="arm_blue"><color rgba="0.15 0.35 0.75 1"/></material>\n',
        '  <material name="rod_orange"><color rgba="0.9 0.55 0.15 1"/></material>\n',
        '  <material name="platform_green"><color rgba="0.2 0.65 0.35 1"/></material>\n',
        '  <link name="base_link">\n',
        _visual(_cylinder(f * 1.3, 0.01), (0.0, 0.0, 0.005), (0.0, 0.0, 0.0), "base_grey"),
        "  </link>\n",
    ]
    for i, alpha in enumerate(ARM_ANGLES, start=1):
        c, s = math.cos(alpha), math.sin(alpha)
        out.append(_joint(f"motor_{i}", "revolute", "base_link", f"upper_arm_{i}",
                          (f * c, f * s, 0.0), (0.0, 0.0, alpha), (0.0, 1.0, 0.0),
                          -math.pi / 2, math.pi / 2, 20.0, 30.0))
        out += [
            f'  <link name="upper_arm_{i}">\n',
            _upper_arm_inertial(params, elbow_mass),
            _visual(_cylinder(0.02, 0.03), (0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0),
                    "base_grey"),
            _visual(_cylinder(_UPPER_ARM_RADIUS, la), (la / 2, 0.0, 0.0),
                    (0.0, math.pi / 2, 0.0), "arm_blue"),
            _visual(_sphere(0.014), (la, 0.0, 0.0), (0.0, 0.0, 0.0), "arm_blue"),
            "  </link>\n",
        ]
        out.append(_joint(f"elbow_{i}_hinge", "revolute", f"upper_arm_{i}", f"elbow_cross_{i}",
                          (la, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                          -math.pi, math.pi, 0.0, 30.0))
        out.append(f'  <link name="elbow_cross_{i}"/>\n')
        out.append(_joint(f"elbow_{i}_swing", "revolute", f"elbow_cross_{i}", f"lower_arm_{i}",
                          (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0),
                          -math.pi / 2, math.pi / 2, 0.0, 30.0))
        out.append(f'  <link name="lower_arm_{i}">\n')
        if not lumped:
            transverse = (mb * lb**2 / 12.0 if params.lower_arm_inertia is None
                          else params.lower_arm_inertia)
            out.append(_inertial(mb, (0.0, 0.0, -lb / 2), (transverse, transverse, 0.0)))
        out.append(_visual(_cylinder(_ROD_RADIUS, lb), (0.0, 0.0, -lb / 2), (0.0, 0.0, 0.0),
                           "rod_orange"))
        out.append("  </link>\n")
    for axis_name, axis, child in (("x", (1.0, 0.0, 0.0), "platform_x_slide"),
                                   ("y", (0.0, 1.0, 0.0), "platform_y_slide"),
                                   ("z", (0.0, 0.0, 1.0), "platform")):
        parent = {"x": "base_link", "y": "platform_x_slide", "z": "platform_y_slide"}[axis_name]
        lower, upper = (-reach, 0.0) if axis_name == "z" else (-reach, reach)
        out.append(_joint(f"platform_{axis_name}", "prismatic", parent, child,
                          (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), axis, lower, upper, 0.0, 10.0))
        if child != "platform":
            out.append(f'  <link name="{child}"/>\n')
    disc = platform_mass * e**2
    out += [
        '  <link name="platform">\n',
        _inertial(platform_mass, (0.0, 0.0, 0.0), (disc / 4, disc / 4, disc / 2)),
        _visual(_cylinder(e * 1.2, 0.008), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "platform_green"),
        "  </link>\n",
    ]
    for i, alpha in enumerate(ARM_ANGLES, start=1):
        out += [
            f'  <loop_joint name="platform_ball_{i}" type="spherical">\n',
            f'    <link1 link="lower_arm_{i}" xyz="{_v(0.0, 0.0, -lb)}" rpy="0 0 0"/>\n',
            f'    <link2 link="platform" xyz="{_v(e * math.cos(alpha), e * math.sin(alpha), 0.0)}"'
            ' rpy="0 0 0"/>\n',
            "  </loop_joint>\n",
        ]
    for i in range(1, 4):
        out += [
            f'  <transmission name="transmission_{i}">\n',
            "    <type>transmission_interface/SimpleTransmission</type>\n",
            f'    <joint name="motor_{i}">\n',
            "      <hardwareInterface>hardware_interface/EffortJointInterface"
            "</hardwareInterface>\n",
            "    </joint>\n",
            f'    <actuator name="actuator_{i}">\n',
            "      <mechanicalReduction>1</mechanicalReduction>\n",
            f'      <drake:rotor_inertia value="{_f(params.motor_inertia)}"/>\n',
            f'      <drake:gear_ratio value="{_f(params.gear_ratio)}"/>\n',
            "    </actuator>\n",
            "  </transmission>\n",
        ]
    out.append("</robot>\n")
    return "".join(out)


def write_urdfs(directory: str | Path, params: DeltaParameters | None = None) -> list[Path]:
    """Write both mass models' URDFs into ``directory``; return the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for mass_model, name in URDF_FILE_NAMES.items():
        path = directory / name
        path.write_text(urdf_text(params, mass_model))
        paths.append(path)
    return paths


def stale_urdfs(directory: str | Path, params: DeltaParameters | None = None) -> list[Path]:
    """Return the committed URDFs in ``directory`` that differ from the generator's output."""
    directory = Path(directory)
    stale = []
    for mass_model, name in URDF_FILE_NAMES.items():
        path = directory / name
        if not path.is_file() or path.read_text() != urdf_text(params, mass_model):
            stale.append(path)
    return stale
