"""Robot and friction parameters (Tables I and II of the paper) as frozen dataclasses.

These are the single source of every physical number in the project: the URDF files, the
closed-form model and the simulator are all derived from them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ParameterError

#: The fields that describe the arms' mass distribution beyond Table II's uniform rods.
MASS_DISTRIBUTION = ("upper_arm_com", "upper_arm_inertia", "lower_arm_inertia")

#: Arm azimuths alpha_i about z_O [rad] (Section 2: 0, 120 and 240 degrees).
ARM_ANGLES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)


def _require(name: str, value: float, ok: bool, expected: str) -> None:
    if not (ok and math.isfinite(value)):
        raise ParameterError(name, value, expected)


@dataclass(frozen=True)
class DeltaParameters:
    """Geometry and masses of a Delta robot; defaults are the paper's Table II.

    Attributes:
        upper_arm_length: L_a, length of each upper (active) arm [m].
        lower_arm_length: L_b, length of each lower arm (parallelogram) [m].
        base_radius: f, radius from the base centre to each actuated joint [m].
        platform_radius: e, radius from the platform centre to each platform joint [m].
        upper_arm_mass: m_a, mass of one upper arm, a uniform rod [kg].
        lower_arm_mass: m_b, mass of one lower arm (both rods of a parallelogram) [kg].
        platform_mass: m_p, mass of the moving platform [kg].
        elbow_mass: m_e, mass lumped at each elbow joint [kg].
        motor_inertia: I_m, rotor inertia of each motor [kg m^2].
        gear_ratio: k_m, gear ratio constant; the rotor adds k_m^2 I_m at the joint [-].
        gravity: g, magnitude of gravity, acting along -z of the base frame [m/s^2].
            Table II prints -9.8 but the text says 9.81 (docs/reading-the-paper.md, errata).
        payload_mass: extra mass carried rigidly by the platform [kg].
        upper_arm_com: distance of an upper arm's centre of mass from its motor axis, along
            the arm [m]; None: L_a / 2 (the uniform rod of Table II). From CAD for a real
            robot.
        upper_arm_inertia: an upper arm's moment of inertia about its centre of mass, around
            the axis parallel to the motor axis [kg m^2]; None: m_a L_a^2 / 12 (uniform rod).
        lower_arm_inertia: a lower arm's (both rods') moment of inertia about its centre of
            mass, around an axis across the rods [kg m^2]; None: m_b L_b^2 / 12 (uniform
            rods). Its centre of mass is at mid-length either way.

    The three mass-distribution fields left at None give exactly the uniform-rod model of
    the paper's Section 2 (the same floats), and are left out of :meth:`as_dict`.

    """

    upper_arm_length: float = 0.18
    lower_arm_length: float = 0.435
    base_radius: float = 0.1
    platform_radius: float = 0.055
    upper_arm_mass: float = 0.190
    lower_arm_mass: float = 0.055
    platform_mass: float = 0.196
    elbow_mass: float = 0.024
    motor_inertia: float = 81.6e-3
    gear_ratio: float = 0.01
    gravity: float = 9.81
    payload_mass: float = 0.0
    upper_arm_com: float | None = None
    upper_arm_inertia: float | None = None
    lower_arm_inertia: float | None = None

    def __post_init__(self) -> None:
        for name in ("upper_arm_length", "lower_arm_length", "base_radius",
                     "platform_radius", "upper_arm_mass", "lower_arm_mass",
                     "platform_mass", "elbow_mass", "gear_ratio"):
            value = getattr(self, name)
            _require(name, value, value > 0.0, "a positive finite number")
        for name in ("motor_inertia", "gravity", "payload_mass"):
            value = getattr(self, name)
            _require(name, value, value >= 0.0, "a non-negative finite number")
        for name in MASS_DISTRIBUTION:
            value = getattr(self, name)
            if value is not None:
                _require(name, value, isinstance(value, int | float) and value > 0.0,
                         "a positive finite number, or None for the uniform rod")
                object.__setattr__(self, name, float(value))
        if self.upper_arm_com is not None and self.upper_arm_com > self.upper_arm_length:
            raise ParameterError("upper_arm_com", self.upper_arm_com,
                                 f"at most the arm's length {self.upper_arm_length:g} m")
        # The chain must assemble at theta = 0 (arms horizontal): the horizontal gap between
        # an elbow and its platform joint must be shorter than the lower arm.
        gap = abs(self.base_radius + self.upper_arm_length - self.platform_radius)
        if not gap < self.lower_arm_length:
            raise ParameterError(
                "lower_arm_length", self.lower_arm_length,
                f"more than |f + L_a - e| = {gap:.6g} m so that the robot assembles at theta = 0",
            )

    def replace(self, **changes: float) -> DeltaParameters:
        """Return a validated copy with some fields changed (for mismatch studies)."""
        return dataclasses.replace(self, **changes)

    def scaled_masses(self, factor: float) -> DeltaParameters:
        """Return a copy with every link and platform mass multiplied by ``factor``."""
        _require("factor", factor, factor > 0.0, "a positive finite number")
        return self.replace(
            upper_arm_mass=self.upper_arm_mass * factor,
            lower_arm_mass=self.lower_arm_mass * factor,
            platform_mass=self.platform_mass * factor,
            elbow_mass=self.elbow_mass * factor,
        )

    @property
    def rotor_inertia(self) -> float:
        """Rotor inertia reflected to each actuated joint, k_m^2 I_m [kg m^2]."""
        return self.gear_ratio**2 * self.motor_inertia

    @property
    def moving_platform_mass(self) -> float:
        """Platform mass including the payload, m_p + payload [kg]."""
        return self.platform_mass + self.payload_mass

    @property
    def uniform_arms(self) -> bool:
        """True when the arms are the uniform rods of Table II (no mass-distribution field)."""
        return all(getattr(self, name) is None for name in MASS_DISTRIBUTION)

    @property
    def upper_arm_com_distance(self) -> float:
        """The upper arm's centre of mass from the motor axis [m] (L_a / 2 for the rod)."""
        return (self.upper_arm_length / 2.0 if self.upper_arm_com is None
                else self.upper_arm_com)

    @property
    def upper_arm_central_inertia(self) -> float:
        """The upper arm's inertia about its centre of mass [kg m^2] (m_a L_a^2 / 12)."""
        if self.upper_arm_inertia is None:
            return self.upper_arm_mass * self.upper_arm_length**2 / 12.0
        return self.upper_arm_inertia

    @property
    def lower_arm_central_inertia(self) -> float:
        """A lower arm's inertia about its centre, across the rods [kg m^2] (m_b L_b^2 / 12)."""
        if self.lower_arm_inertia is None:
            return self.lower_arm_mass * self.lower_arm_length**2 / 12.0
        return self.lower_arm_inertia

    @property
    def upper_arm_joint_inertia(self) -> float:
        """The upper arm's inertia about its motor axis [kg m^2] (m_a L_a^2 / 3 for the rod)."""
        c = self.upper_arm_com_distance
        return self.upper_arm_central_inertia + self.upper_arm_mass * c * c

    @property
    def known_inertia(self) -> float:
        """The diagonal inertia I of Eq. (3), one joint [kg m^2].

        Section 2: I = k_m^2 I_m + L_a^2 (m_a/3 + m_e + 2/3 m_b). With Table II this is
        4.0258e-3 kg m^2; the other reading of the paper (I_m not scaled by k_m^2) is had by
        ``replace(gear_ratio=1.0)`` (docs/reading-the-paper.md, "Known inertia"). For an
        arm whose mass distribution is given (CAD), the same sum with the arm's own inertia
        about its axis in place of m_a L_a^2 / 3: k_m^2 I_m + I_a + L_a^2 (m_e + 2/3 m_b).
        """
        la = self.upper_arm_length
        if self.uniform_arms:  # Eq. (3) as printed, the same floats as ever
            return self.rotor_inertia + la**2 * (
                self.upper_arm_mass / 3.0 + self.elbow_mass + 2.0 / 3.0 * self.lower_arm_mass
            )
        return self.rotor_inertia + self.upper_arm_joint_inertia + la**2 * (
            self.elbow_mass + 2.0 / 3.0 * self.lower_arm_mass)

    @property
    def known_inertia_matrix(self) -> np.ndarray:
        """I of Eq. (3) as a (3, 3) diagonal matrix [kg m^2]."""
        return self.known_inertia * np.eye(3)

    def as_dict(self) -> dict[str, float]:
        """All fields as a plain dictionary (for JSON records); unset mass distributions out."""
        return {k: v for k, v in dataclasses.asdict(self).items()
                if not (k in MASS_DISTRIBUTION and v is None)}


def _vector(name: str, value: object) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in np.atleast_1d(np.asarray(value)))
    except (TypeError, ValueError):  # words, None, a mapping, a matrix
        raise ParameterError(name, value, "a number or a sequence of numbers") from None
    if not values:
        raise ParameterError(name, value, "at least one value")
    for i, v in enumerate(values):
        _require(f"{name}[{i}]", v, v >= 0.0, "a non-negative finite number")
    return values


@dataclass(frozen=True)
class FrictionParameters:
    """Joint friction of Section 6, one value per actuated joint; defaults are Table I.

    Each coefficient is a tuple with one value per joint (three for the Delta; any number
    for a serial arm), all of the same length.

    tau_f = g1 (tanh(g2 w) - tanh(g3 w)) + g4 tanh(g5 w) + g6 w, w the joint rate [rad/s].

    Attributes:
        gamma1: Stribeck amplitude [N m].
        gamma2: first Stribeck rate constant [s/rad].
        gamma3: second Stribeck rate constant [s/rad]. With Table I, gamma2 = gamma3 and the
            Stribeck term vanishes (docs/reading-the-paper.md, errata); the general law is kept.
        gamma4: Coulomb level [N m].
        gamma5: Coulomb smoothing rate [s/rad].
        gamma6: viscous coefficient [N m s/rad].

    """

    gamma1: tuple[float, ...] = (0.7, 0.6, 5.0)
    gamma2: tuple[float, ...] = (10.0, 10.0, 10.0)
    gamma3: tuple[float, ...] = (10.0, 10.0, 10.0)
    gamma4: tuple[float, ...] = (0.6, 0.5, 0.4)
    gamma5: tuple[float, ...] = (50.0, 100.0, 10.0)
    gamma6: tuple[float, ...] = (0.9, 0.9, 0.9)
    _arrays: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)
    _stribeck: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("gamma1", "gamma2", "gamma3", "gamma4", "gamma5", "gamma6"):
            object.__setattr__(self, name, _vector(name, getattr(self, name)))
        lengths = {len(getattr(self, f"gamma{k}")) for k in range(1, 7)}
        if len(lengths) != 1:
            raise ParameterError("gamma1..gamma6", {f"gamma{k}": getattr(self, f"gamma{k}")
                                                    for k in range(1, 7)},
                                 "the same number of values (one per joint) in each")
        arrays = tuple(np.array(getattr(self, f"gamma{k}")) for k in range(1, 7))
        object.__setattr__(self, "_arrays", arrays)
        g1, g2, g3 = arrays[:3]  # the Stribeck term is identically zero when False
        object.__setattr__(self, "_stribeck", bool(np.any((g1 != 0) & (g2 != g3))))

    def without_viscous(self) -> FrictionParameters:
        """The same law with g6 = 0.

        What is left where an engine takes the viscous term as its own joint damping.
        """
        return dataclasses.replace(self, gamma6=(0.0,) * len(self.gamma6))

    @classmethod
    def none(cls, n_joints: int = 3) -> FrictionParameters:
        """Frictionless joints."""
        zero = (0.0,) * n_joints
        return cls(zero, zero, zero, zero, zero, zero)

    @classmethod
    def uniform(cls, n_joints: int, coulomb: float, coulomb_rate: float,
                viscous: float) -> FrictionParameters:
        """The same Coulomb (level [N m], rate [s/rad]) and viscous [N m s/rad] on every joint."""
        def rep(x: float) -> tuple[float, ...]:
            return (x,) * n_joints

        return cls(rep(0.0), rep(0.0), rep(0.0), rep(coulomb), rep(coulomb_rate), rep(viscous))

    @classmethod
    def from_dict(cls, data: dict) -> FrictionParameters:
        """From a mapping with keys gamma1..gamma6 (as written by :meth:`as_dict`)."""
        unknown = set(data) - {f"gamma{k}" for k in range(1, 7)}
        if unknown:
            raise ParameterError("friction", sorted(unknown), "only the keys gamma1..gamma6")
        missing = [f"gamma{k}" for k in range(1, 7) if f"gamma{k}" not in data]
        if missing:
            raise ParameterError("friction", missing, "all of gamma1..gamma6")
        return cls(**{k: tuple(v) for k, v in data.items()})

    @property
    def n_joints(self) -> int:
        """Number of joints described."""
        return len(self.gamma1)

    def replace(self, **changes: object) -> FrictionParameters:
        """Return a validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def scaled(self, factor: float) -> FrictionParameters:
        """Return a copy with every torque level (gamma1, gamma4, gamma6) times ``factor``."""
        _require("factor", factor, factor >= 0.0, "a non-negative finite number")
        g1, _, _, g4, _, g6 = self._arrays
        return self.replace(gamma1=tuple(g1 * factor), gamma4=tuple(g4 * factor),
                            gamma6=tuple(g6 * factor))

    def torque(self, theta_dot: np.ndarray) -> np.ndarray:
        """Friction torque tau_F opposing the joint rates ``theta_dot`` [rad/s] -> [N m].

        Section 6 (Ref. [37]): g1 (tanh(g2 w) - tanh(g3 w)) + g4 tanh(g5 w) + g6 w.
        """
        g1, g2, g3, g4, g5, g6 = self._arrays
        w = np.asarray(theta_dot)
        if not self._stribeck:  # g2 = g3 (Table I) or g1 = 0: the same result, to the bit
            return g4 * np.tanh(g5 * w) + g6 * w
        return g1 * (np.tanh(g2 * w) - np.tanh(g3 * w)) + g4 * np.tanh(g5 * w) + g6 * w

    def as_dict(self) -> dict[str, list[float]]:
        """All coefficients as a plain dictionary (for JSON records)."""
        return {f"gamma{k}": list(getattr(self, f"gamma{k}")) for k in range(1, 7)}
