"""An MJCF of the same Delta, generated from the same :class:`DeltaParameters`.

The tree mirrors the URDF's (``delta_pin.robot.urdf_writer``): motors, universal elbows, one
equivalent rod per parallelogram, a platform on three slides, and the three ball joints
as ``<equality><connect site1 site2>`` constraints, which MuJoCo enforces softly. Two
departures MuJoCo imposes: moving bodies must have mass and inertia, so the massless
intermediate bodies (elbow crosses, platform slides) get 1e-6 kg and the rods' zero axial
inertia becomes 1e-9 kg m^2. Both change the dynamics by far less than the soft closures
do (the cross-check in ``delta_pin.bench.mujoco_plant`` measures the total).
"""

from __future__ import annotations

import math

from ..robot.parameters import ARM_ANGLES, DeltaParameters

#: Mass given to MuJoCo's otherwise massless intermediate bodies [kg].
TINY_MASS = 1e-6
#: Inertia put where a thin rod has none [kg m^2].
TINY_INERTIA = 1e-9


def _f(x: float) -> str:
    return "0" if x == 0 else repr(float(x))


def mjcf_text(params: DeltaParameters | None = None, timestep: float = 1e-3) -> str:
    """The distributed-mass Delta as MJCF text, with ``timestep`` [s]."""
    p = params or DeltaParameters()
    la, lb, f, e = p.upper_arm_length, p.lower_arm_length, p.base_radius, p.platform_radius
    ma, me, mb = p.upper_arm_mass, p.elbow_mass, p.lower_arm_mass
    mass = ma + me
    xc = (ma * la / 2 + me * la) / mass
    arm_i = ma * la**2 / 12 + ma * (la / 2 - xc) ** 2 + me * (la - xc) ** 2
    rod_i = mb * lb**2 / 12
    tiny = f'mass="{_f(TINY_MASS)}" diaginertia="{_f(TINY_INERTIA)} {_f(TINY_INERTIA)} ' \
           f'{_f(TINY_INERTIA)}"'
    out = ['<mujoco model="delta_distributed">',
           '  <compiler angle="radian"/>',
           f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-p.gravity)}"/>',
           "  <worldbody>"]
    for i, alpha in enumerate(ARM_ANGLES, start=1):
        c, s = math.cos(alpha), math.sin(alpha)
        out += [
            f'    <body name="upper_arm_{i}" pos="{_f(f * c)} {_f(f * s)} 0" '
            f'euler="0 0 {_f(alpha)}">',
            f'      <joint name="motor_{i}" type="hinge" axis="0 1 0" '
            f'armature="{_f(p.rotor_inertia)}"/>',
            f'      <inertial pos="{_f(xc)} 0 0" mass="{_f(mass)}" '
            f'diaginertia="{_f(TINY_INERTIA)} {_f(arm_i)} {_f(arm_i)}"/>',
            f'      <geom type="capsule" fromto="0 0 0 {_f(la)} 0 0" size="0.01" '
            'contype="0" conaffinity="0"/>',
            f'      <body name="elbow_cross_{i}" pos="{_f(la)} 0 0">',
            f'        <joint name="elbow_{i}_hinge" type="hinge" axis="0 1 0"/>',
            f'        <inertial pos="0 0 0" {tiny}/>',
            f'        <body name="lower_arm_{i}">',
            f'          <joint name="elbow_{i}_swing" type="hinge" axis="1 0 0"/>',
            f'          <inertial pos="0 0 {_f(-lb / 2)}" mass="{_f(mb)}" '
            f'diaginertia="{_f(rod_i)} {_f(rod_i)} {_f(TINY_INERTIA)}"/>',
            f'          <geom type="capsule" fromto="0 0 0 0 0 {_f(-lb)}" size="0.006" '
            'contype="0" conaffinity="0"/>',
            f'          <site name="tip_{i}" pos="0 0 {_f(-lb)}"/>',
            "        </body>",
            "      </body>",
            "    </body>",
        ]
    plat = p.moving_platform_mass
    disc = plat * e**2
    out += [
        '    <body name="platform_x_slide">',
        '      <joint name="platform_x" type="slide" axis="1 0 0"/>',
        f"      <inertial pos=\"0 0 0\" {tiny}/>",
        '      <body name="platform_y_slide">',
        '        <joint name="platform_y" type="slide" axis="0 1 0"/>',
        f"        <inertial pos=\"0 0 0\" {tiny}/>",
        '        <body name="platform">',
        '          <joint name="platform_z" type="slide" axis="0 0 1"/>',
        f'          <inertial pos="0 0 0" mass="{_f(plat)}" '
        f'diaginertia="{_f(disc / 4)} {_f(disc / 4)} {_f(disc / 2)}"/>',
        f'          <geom type="cylinder" size="{_f(e * 1.2)} 0.004" contype="0" '
        'conaffinity="0"/>',
    ]
    for i, alpha in enumerate(ARM_ANGLES, start=1):
        out.append(f'          <site name="ball_{i}" pos="{_f(e * math.cos(alpha))} '
                   f'{_f(e * math.sin(alpha))} 0"/>')
    out += ["        </body>", "      </body>", "    </body>", "  </worldbody>",
            "  <equality>"]
    out += [f'    <connect name="platform_ball_{i}" site1="tip_{i}" site2="ball_{i}"/>'
            for i in (1, 2, 3)]
    out += ["  </equality>", "  <actuator>"]
    out += [f'    <motor name="actuator_{i}" joint="motor_{i}" gear="1"/>' for i in (1, 2, 3)]
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)
