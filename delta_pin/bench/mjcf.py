"""An MJCF of the same Delta, generated from the same :class:`DeltaParameters`.

The tree mirrors the URDF's (``delta_pin.robot.urdf_writer``): motors, universal elbows, one
equivalent rod per parallelogram, a platform on three slides, and the three ball joints
as ``<equality><connect site1 site2>`` constraints, which MuJoCo enforces softly unless
told otherwise. MuJoCo refuses moving bodies without mass, so the tree's massless
intermediate bodies (elbow crosses, platform slides) either get a placeholder mass
(``bodies="chain"``, the URDF's tree body for body) or disappear: MuJoCo composes several
joints declared in one body in their order, each axis turned by the joints before it,
which is exactly the chain of hinges (or slides) through massless bodies at one point
(``bodies="merged"``, no placeholder left). A thin rod's zero axial inertia becomes
``placeholder_inertia``. The cross-check in ``delta_pin.bench.crosscheck`` measures what is
left of these departures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..exceptions import ParameterError
from ..robot.parameters import ARM_ANGLES, DeltaParameters, FrictionParameters

#: Mass given to MuJoCo's otherwise massless intermediate bodies [kg].
TINY_MASS = 1e-6
#: Inertia put where a thin rod has none [kg m^2].
TINY_INERTIA = 1e-9

#: Where the friction law's viscous term g6 w goes, each way and what it means.
VISCOUS_PATHS = {
    "callback": "with the rest of the law, as a passive force (explicit in every integrator)",
    "damping": "MuJoCo's joint damping on the motors (implicit in Euler and implicitfast)",
}
#: How the tree's massless intermediate bodies are written, each way and what it means.
BODY_LAYOUTS = {
    "chain": "one body per URDF link, the massless ones given placeholder_mass",
    "merged": "the elbow's two hinges and the platform's three slides each in one body "
              "(MuJoCo composes a body's joints in order): no placeholder mass",
}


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
        viscous: where the viscous friction goes (``VISCOUS_PATHS``).
        bodies: how the massless intermediate bodies are written (``BODY_LAYOUTS``).
        tolerance: the constraint solver's tolerance [-] (None: MuJoCo's default, 1e-8).
        iterations: the constraint solver's iteration limit [-] (None: MuJoCo's, 100).

    """

    closure: str = "soft"
    solref_steps: float = 2.0
    placeholder_mass: float = TINY_MASS
    placeholder_inertia: float = TINY_INERTIA
    viscous: str = "callback"
    bodies: str = "chain"
    tolerance: float | None = None
    iterations: int | None = None

    def __post_init__(self) -> None:
        if self.closure not in ("soft", "stiff"):
            raise ParameterError("closure", self.closure, "soft or stiff")
        for name, choices in (("viscous", VISCOUS_PATHS), ("bodies", BODY_LAYOUTS)):
            if getattr(self, name) not in choices:
                raise ParameterError(name, getattr(self, name), f"one of {tuple(choices)}")
        if self.tolerance is not None and not self.tolerance > 0:
            raise ParameterError("tolerance", self.tolerance, "a positive number or None")
        if self.iterations is not None and not (isinstance(self.iterations, int)
                                                and self.iterations >= 1):
            raise ParameterError("iterations", self.iterations, "a whole number >= 1 or None")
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


    def describe(self) -> str:
        """A short label of what differs from the default set-up."""
        parts = [self.closure if self.closure == "soft" else
                 f"stiff {self.solref_steps:g} dt"]
        parts.append("no placeholders" if self.bodies == "merged" else
                     f"placeholders {self.placeholder_mass:g} kg")
        if self.viscous == "damping":
            parts.append("damping")
        if self.tolerance is not None:
            parts.append(f"tol {self.tolerance:g}")
        return ", ".join(parts)


#: The MJCF as delta-pin first wrote it: MuJoCo's defaults, 1e-6 kg placeholders.
DEFAULT_SETUP = MujocoSetup()
#: As a MuJoCo expert would set it up (an outside check, 2026-12-21, and its advice): stiff
#: closures, no placeholder masses (the joints merged into their bodies), the viscous
#: friction as joint damping.
EXPERT_SETUP = MujocoSetup("stiff", 2.0, 1e-10, 1e-12, viscous="damping", bodies="merged",
                           tolerance=1e-12, iterations=200)


def _f(x: float) -> str:
    return "0" if x == 0 else repr(float(x))


def mjcf_text(params: DeltaParameters | None = None, timestep: float = 1e-3,
              setup: MujocoSetup = DEFAULT_SETUP,
              friction: FrictionParameters | None = None) -> str:
    """The distributed-mass Delta as MJCF text, with ``timestep`` [s] and ``setup``.

    With ``setup.viscous == "damping"`` the motors' joint damping is ``friction``'s gamma6
    (Table I's when None); otherwise the MJCF has no friction of its own.
    """
    p = params or DeltaParameters()
    viscous = (friction or FrictionParameters()).gamma6
    merged = setup.bodies == "merged"
    la, lb, f, e = p.upper_arm_length, p.lower_arm_length, p.base_radius, p.platform_radius
    ma, me, mb = p.upper_arm_mass, p.elbow_mass, p.lower_arm_mass
    mass = ma + me
    xc = (ma * la / 2 + me * la) / mass
    arm_i = ma * la**2 / 12 + ma * (la / 2 - xc) ** 2 + me * (la - xc) ** 2
    rod_i = mb * lb**2 / 12
    small = setup.placeholder_inertia
    tiny = f'mass="{_f(setup.placeholder_mass)}" diaginertia="{_f(small)} {_f(small)} ' \
           f'{_f(small)}"'
    solver = "".join(f' {k}="{v}"' for k, v in (("tolerance", setup.tolerance),
                                                  ("iterations", setup.iterations))
                     if v is not None)
    out = ['<mujoco model="delta_distributed">',
           '  <compiler angle="radian"/>',
           f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-p.gravity)}"{solver}/>',
           "  <worldbody>"]
    hinge = "elbow_{i}_hinge"
    for i, alpha in enumerate(ARM_ANGLES, start=1):
        c, s = math.cos(alpha), math.sin(alpha)
        damping = (f' damping="{_f(viscous[i - 1])}"' if setup.viscous == "damping" else "")
        rod = [f'joint name="elbow_{i}_swing" type="hinge" axis="1 0 0"/>',
               f'inertial pos="0 0 {_f(-lb / 2)}" mass="{_f(mb)}" '
               f'diaginertia="{_f(rod_i)} {_f(rod_i)} {_f(small)}"/>',
               f'geom type="capsule" fromto="0 0 0 0 0 {_f(-lb)}" size="0.006" '
               'contype="0" conaffinity="0"/>',
               f'site name="tip_{i}" pos="0 0 {_f(-lb)}"/>']
        out += [
            f'    <body name="upper_arm_{i}" pos="{_f(f * c)} {_f(f * s)} 0" '
            f'euler="0 0 {_f(alpha)}">',
            f'      <joint name="motor_{i}" type="hinge" axis="0 1 0" '
            f'armature="{_f(p.rotor_inertia)}"{damping}/>',
            f'      <inertial pos="{_f(xc)} 0 0" mass="{_f(mass)}" '
            f'diaginertia="{_f(small)} {_f(arm_i)} {_f(arm_i)}"/>',
            f'      <geom type="capsule" fromto="0 0 0 {_f(la)} 0 0" size="0.01" '
            'contype="0" conaffinity="0"/>']
        if merged:  # the hinge then the swing, composed in this one body
            out += [f'      <body name="lower_arm_{i}" pos="{_f(la)} 0 0">',
                    f'        <joint name="{hinge.format(i=i)}" type="hinge" axis="0 1 0"/>']
            out += ["        <" + line for line in rod] + ["      </body>"]
        else:
            out += [f'      <body name="elbow_cross_{i}" pos="{_f(la)} 0 0">',
                    f'        <joint name="{hinge.format(i=i)}" type="hinge" axis="0 1 0"/>',
                    f'        <inertial pos="0 0 0" {tiny}/>',
                    f'        <body name="lower_arm_{i}">']
            out += ["          <" + line for line in rod] + ["        </body>", "      </body>"]
        out.append("    </body>")
    plat = p.moving_platform_mass
    disc = plat * e**2
    slides = [f'<joint name="platform_{a}" type="slide" axis="{axis}"/>'
              for a, axis in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))]
    if merged:  # three slides composed in the platform's body
        depth = 2
        out += ['    <body name="platform">'] + ["      " + j for j in slides]
    else:
        depth = 4
        out += ['    <body name="platform_x_slide">', "      " + slides[0],
                f'      <inertial pos="0 0 0" {tiny}/>',
                '      <body name="platform_y_slide">', "        " + slides[1],
                f'        <inertial pos="0 0 0" {tiny}/>',
                '        <body name="platform">', "          " + slides[2]]
    pad = "  " * (depth + 1)
    out += [f'{pad}<inertial pos="0 0 0" mass="{_f(plat)}" '
            f'diaginertia="{_f(disc / 4)} {_f(disc / 4)} {_f(disc / 2)}"/>',
            f'{pad}<geom type="cylinder" size="{_f(e * 1.2)} 0.004" contype="0" '
            'conaffinity="0"/>']
    for i, alpha in enumerate(ARM_ANGLES, start=1):
        out.append(f'{pad}<site name="ball_{i}" pos="{_f(e * math.cos(alpha))} '
                   f'{_f(e * math.sin(alpha))} 0"/>')
    out += ["  " * k + "</body>" for k in range(depth, 1, -1)]
    out += ["  </worldbody>", "  <equality>"]
    out += [f'    <connect name="platform_ball_{i}" site1="tip_{i}" site2="ball_{i}"'
            f'{setup.connect_attributes(timestep)}/>' for i in (1, 2, 3)]
    out += ["  </equality>", "  <actuator>"]
    out += [f'    <motor name="actuator_{i}" joint="motor_{i}" gear="1"/>' for i in (1, 2, 3)]
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)
