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
from dataclasses import dataclass

from ..exceptions import ParameterError
from ..robot.parameters import ARM_ANGLES, DeltaParameters

#: Mass given to MuJoCo's otherwise massless intermediate bodies [kg].
TINY_MASS = 1e-6
#: Inertia put where a thin rod has none [kg m^2].
TINY_INERTIA = 1e-9


@dataclass(frozen=True)
class MujocoSetup:
    """How the MJCF sets MuJoCo up where the robot leaves it a choice.

    Attributes:
        closure: ``soft`` (MuJoCo's default ``solref``/``solimp`` on the ball joints'
            ``<connect>``: gaps of about a millimetre) or ``stiff`` (``solimp`` =
            0.9999 0.9999 0.001 0.5 2 and ``solref`` = ``solref_steps`` timesteps, damping
            ratio 1: what MuJoCo's documentation advises for hard equality constraints).
        solref_steps: the stiff closures' time constant in timesteps [-] (MuJoCo needs at
            least 2 for stability).
        placeholder_mass: given to the massless intermediate bodies [kg].
        placeholder_inertia: their inertia, and a thin rod's axial one [kg m^2].

    """

    closure: str = "soft"
    solref_steps: float = 2.0
    placeholder_mass: float = TINY_MASS
    placeholder_inertia: float = TINY_INERTIA

    def __post_init__(self) -> None:
        if self.closure not in ("soft", "stiff"):
            raise ParameterError("closure", self.closure, "soft or stiff")
        if not self.solref_steps >= 2.0:
            raise ParameterError("solref_steps", self.solref_steps,
                                 "at least 2 timesteps (MuJoCo's stability limit)")
        for name in ("placeholder_mass", "placeholder_inertia"):
            if not getattr(self, name) > 0:
                raise ParameterError(name, getattr(self, name), "a positive number")

    def connect_attributes(self, timestep: float) -> str:
        """The ``<connect>`` element's solver attributes (none for MuJoCo's defaults)."""
        if self.closure == "soft":
            return ""
        return (f' solref="{_f(self.solref_steps * timestep)} 1"'
                ' solimp="0.9999 0.9999 0.001 0.5 2"')


#: The MJCF as delta-pin first wrote it: MuJoCo's defaults, 1e-6 kg placeholders.
DEFAULT_SETUP = MujocoSetup()
#: As a MuJoCo expert would set it up (an outside check, 2026-12-21): stiff closures and
#: placeholders too light to matter (1e-10 kg).
EXPERT_SETUP = MujocoSetup("stiff", 2.0, 1e-10, 1e-12)


def _f(x: float) -> str:
    return "0" if x == 0 else repr(float(x))


def mjcf_text(params: DeltaParameters | None = None, timestep: float = 1e-3,
              setup: MujocoSetup = DEFAULT_SETUP) -> str:
    """The distributed-mass Delta as MJCF text, with ``timestep`` [s] and ``setup``."""
    p = params or DeltaParameters()
    la, lb, f, e = p.upper_arm_length, p.lower_arm_length, p.base_radius, p.platform_radius
    ma, me, mb = p.upper_arm_mass, p.elbow_mass, p.lower_arm_mass
    mass = ma + me
    xc = (ma * la / 2 + me * la) / mass
    arm_i = ma * la**2 / 12 + ma * (la / 2 - xc) ** 2 + me * (la - xc) ** 2
    rod_i = mb * lb**2 / 12
    small = setup.placeholder_inertia
    tiny = f'mass="{_f(setup.placeholder_mass)}" diaginertia="{_f(small)} {_f(small)} ' \
           f'{_f(small)}"'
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
            f'diaginertia="{_f(small)} {_f(arm_i)} {_f(arm_i)}"/>',
            f'      <geom type="capsule" fromto="0 0 0 {_f(la)} 0 0" size="0.01" '
            'contype="0" conaffinity="0"/>',
            f'      <body name="elbow_cross_{i}" pos="{_f(la)} 0 0">',
            f'        <joint name="elbow_{i}_hinge" type="hinge" axis="0 1 0"/>',
            f'        <inertial pos="0 0 0" {tiny}/>',
            f'        <body name="lower_arm_{i}">',
            f'          <joint name="elbow_{i}_swing" type="hinge" axis="1 0 0"/>',
            f'          <inertial pos="0 0 {_f(-lb / 2)}" mass="{_f(mb)}" '
            f'diaginertia="{_f(rod_i)} {_f(rod_i)} {_f(small)}"/>',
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
    out += [f'    <connect name="platform_ball_{i}" site1="tip_{i}" site2="ball_{i}"'
            f'{setup.connect_attributes(timestep)}/>' for i in (1, 2, 3)]
    out += ["  </equality>", "  <actuator>"]
    out += [f'    <motor name="actuator_{i}" joint="motor_{i}" gear="1"/>' for i in (1, 2, 3)]
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)
