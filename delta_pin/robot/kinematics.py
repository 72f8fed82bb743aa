"""Closed-form kinematics of the Delta (no Pinocchio): IK, FK, Jacobian and its drift.

Conventions (docs/conventions.md): arm i sits at f (cos a_i, sin a_i, 0) with axis
Rz(a_i) y; its elbow is at Rz(a_i) (f + L_a cos t_i, 0, -L_a sin t_i); platform joint i is at
p + e (cos a_i, sin a_i, 0). Loop i closes when |elbow_i - platform joint_i| = L_b.
Assembly branch: elbows outward, platform below the base.

These serve as the initial guess and as the independent check of the Pinocchio model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import (
    AssemblyError,
    NonFiniteError,
    ParameterError,
    SingularConfigurationError,
    UnreachableError,
)
from .parameters import ARM_ANGLES, DeltaParameters

#: Bound on the condition number of the 3x3 matrices of the velocity relation
#: A p_dot = B theta_dot. Past it the configuration is called singular: with double
#: precision, a condition number of 1e8 leaves about 8 significant digits in J.
SINGULARITY_CONDITION_BOUND = 1.0e8


@dataclass(frozen=True)
class DeltaGeometry:
    """The four lengths and three azimuths that fix a Delta's kinematics.

    Attributes:
        base_radius: f [m].
        platform_radius: e [m].
        upper_arm_length: L_a [m].
        lower_arm_length: L_b [m].
        arm_angles: alpha_i [rad].

    """

    base_radius: float
    platform_radius: float
    upper_arm_length: float
    lower_arm_length: float
    arm_angles: tuple[float, float, float] = ARM_ANGLES

    def __post_init__(self) -> None:
        for name in ("base_radius", "platform_radius", "upper_arm_length", "lower_arm_length"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(name, value, "a positive finite length in m")
        object.__setattr__(self, "_rot", np.array([
            [[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]]
            for a in self.arm_angles]))
        # Rz(alpha_i) maps the arm's local (x, 0, z) to x u_i + z e_z, u_i its first column:
        # the points below are formed from u_i so (the same values as the rotations give,
        # at a fraction of an einsum's cost: the simulator checks them every 20 samples).
        object.__setattr__(self, "_u", np.ascontiguousarray(self._rot[:, :, 0]))

    @classmethod
    def from_parameters(cls, params: DeltaParameters) -> DeltaGeometry:
        """The geometry of ``params``."""
        return cls(params.base_radius, params.platform_radius, params.upper_arm_length,
                   params.lower_arm_length)

    @property
    def rotations(self) -> np.ndarray:
        """Rz(alpha_i), shape (3, 3, 3) [-]."""
        return self._rot  # type: ignore[attr-defined]

    # -- points -------------------------------------------------------------------------
    def elbows(self, theta: np.ndarray) -> np.ndarray:
        """Elbow positions, rows i = 1..3 [m]."""
        la, f = self.upper_arm_length, self.base_radius
        theta = _vector("theta", theta, "angles in rad")
        out = self._u * (f + la * np.cos(theta))[:, None]  # Rz(alpha_i) (f + L_a c, 0, -L_a s)
        out[:, 2] = -la * np.sin(theta)
        return out

    def shoulders(self) -> np.ndarray:
        """Actuated joint positions, rows i = 1..3 [m]."""
        return self.rotations[:, :, 0] * self.base_radius

    def platform_joints(self, p: np.ndarray) -> np.ndarray:
        """Platform joint positions for platform centre ``p``, rows i = 1..3 [m]."""
        return _vector("p", p, "coordinates in m")[None, :] + self._u * self.platform_radius

    # -- position -----------------------------------------------------------------------
    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        """Actuated angles that put the platform centre at ``p`` [m] -> [rad].

        Each arm solves A cos t + B sin t = C with A = -2 L_a x, B = 2 L_a z and
        C = L_b^2 - L_a^2 - |(x, y, z)|^2, (x, y, z) = Rz(-a_i) p + (e - f, 0, 0); the
        elbow-outward branch is t = atan2(B, A) + acos(C / hypot(A, B)).

        Raises:
            UnreachableError: naming the point and the first arm that cannot reach it.

        """
        p = _vector("p", p, "coordinates in m (the platform centre)")
        if not np.all(np.isfinite(p)):
            raise ParameterError("p", p, "a finite platform position in m")
        la, lb = self.upper_arm_length, self.lower_arm_length
        theta = np.empty(3)
        for i in range(3):
            x, y, z = self.rotations[i].T @ p + (self.platform_radius - self.base_radius, 0, 0)
            a, b = -2.0 * la * x, 2.0 * la * z
            c = lb**2 - la**2 - x * x - y * y - z * z
            r = math.hypot(a, b)
            if abs(c) > r:
                raise UnreachableError(p, i + 1, "the lower arm cannot span the distance")
            if r == 0.0:  # then c = 0: the point is at L_b from every elbow position
                raise UnreachableError(p, i + 1, "the point lies on the arm's hinge axis, "
                                                 "where every angle reaches it")
            theta[i] = math.atan2(b, a) + math.acos(c / r)
        theta = (theta + math.pi) % (2 * math.pi) - math.pi
        return theta

    def forward_kinematics(self, theta: np.ndarray) -> np.ndarray:
        """Platform centre for actuated angles ``theta`` [rad] -> [m], lower intersection.

        The three spheres of radius L_b about the elbows shifted inward by e meet in two
        points mirrored about the plane of the centres; the platform is the one below.

        Raises:
            AssemblyError: when the spheres do not meet.

        """
        theta = _check_theta(theta)
        c = self.elbows(theta) - self.rotations[:, :, 0] * self.platform_radius
        lb = self.lower_arm_length
        # Two linear equations from differences of the sphere equations, plus the quadratic.
        a = 2.0 * (c[1:] - c[0])
        rhs = np.sum(c[1:] ** 2, axis=1) - np.sum(c[0] ** 2)
        n = np.cross(a[0], a[1])
        nn = float(n @ n)
        if nn < 1e-30:
            raise AssemblyError(theta, "the three elbow centres are collinear")
        # Particular solution of a x = rhs lying in the plane spanned by the rows of a.
        x0 = np.cross(rhs[0] * a[1] - rhs[1] * a[0], n) / nn
        d = x0 - c[0]
        bq = float(d @ n)
        cq = float(d @ d) - lb**2
        disc = bq * bq - nn * cq
        if disc < 0.0:
            raise AssemblyError(theta, "the lower arms cannot all reach one platform position")
        root = math.sqrt(disc)
        candidates = [x0 + n * (-bq + root) / nn, x0 + n * (-bq - root) / nn]
        p = min(candidates, key=lambda x: x[2])
        if not p[2] < 0.0:
            raise AssemblyError(theta, "the only assembly has the platform above the base")
        return p

    # -- velocity and acceleration ------------------------------------------------------
    def _velocity_matrices(self, theta: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        la = self.upper_arm_length
        d = self.platform_joints(p) - self.elbows(theta)  # rows d_i = B_i - E_i
        de = self._u * (-la * np.sin(theta))[:, None]  # dE_i/dt_i = Rz(alpha_i) (-L_a s, 0, -L_a c)
        de[:, 2] = -la * np.cos(theta)
        return d, de

    def jacobian(self, theta: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        """J with p_dot = J theta_dot, from A p_dot = B theta_dot [m/rad].

        Loop i: d_i . (p_dot - dE_i/dt_i t_i_dot) = 0 with d_i = B_i - E_i, so A has rows
        d_i and B = diag(d_i . dE_i/dt_i).

        Raises:
            SingularConfigurationError: when A (parallel) or B (serial) has a condition
                number past ``SINGULARITY_CONDITION_BOUND``.

        """
        _, d, _, b = self._conditioned(theta, p)
        return np.linalg.solve(d, np.diag(b))

    def check_conditioning(self, theta: np.ndarray, p: np.ndarray | None = None) -> None:
        """Refuse ``theta`` (platform at ``p``) near a singularity, as :meth:`jacobian` does.

        The same test without the solve, for a guard that needs no Jacobian.

        Raises:
            SingularConfigurationError: as :meth:`jacobian`.

        """
        self._conditioned(theta, p)

    def jacobian_drift(self, theta: np.ndarray, theta_dot: np.ndarray,
                       p: np.ndarray | None = None) -> np.ndarray:
        """J_dot theta_dot, the platform acceleration at zero joint acceleration [m/s^2].

        Differentiating A p_dot = B theta_dot: A p_ddot = B theta_ddot + B_dot theta_dot -
        A_dot p_dot, so J_dot theta_dot = A^-1 (B_dot theta_dot - A_dot p_dot).
        """
        theta, d, de, b = self._conditioned(theta, p)
        theta_dot = _vector("theta_dot", theta_dot, "rates in rad/s")
        la = self.upper_arm_length
        p_dot = np.linalg.solve(d, b * theta_dot)
        s, c = np.sin(theta), np.cos(theta)
        dde = np.einsum("ijk,ik->ij", self.rotations,
                        np.stack([-la * c, np.zeros(3), la * s], axis=1))  # d2E_i/dt_i2
        d_dot = p_dot[None, :] - de * theta_dot[:, None]
        b_dot = np.einsum("ij,ij->i", d_dot, de) + np.einsum("ij,ij->i", d, dde) * theta_dot
        return np.linalg.solve(d, b_dot * theta_dot - d_dot @ p_dot)

    def _conditioned(self, theta: np.ndarray, p: np.ndarray | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The velocity relation's terms, once A and B pass the conditioning test.

        Returns theta (checked), A's rows d, dE_i/dt_i and B's diagonal b; the platform is
        found from ``theta`` when ``p`` is None.
        """
        theta = _check_theta(theta)
        p = self.forward_kinematics(theta) if p is None else _vector("p", p, "coordinates in m")
        d, de = self._velocity_matrices(theta, p)
        b = np.einsum("ij,ij->i", d, de)
        self._check_conditioning(theta, d, b)
        return theta, d, de, b

    def _check_conditioning(self, theta: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
        """Refuse parallel (A) and serial (B) singularities past the documented bound.

        A's rows are lower-arm vectors of length L_b, so cond(A) is scale-free. B is
        diagonal with |b_i| <= L_a L_b, reached with the lower arm perpendicular to the
        upper arm's motion; L_a L_b / min |b_i| is its scale-free condition number.
        """
        if not _surely_conditioned(a.tolist()):
            largest, _, smallest = np.linalg.svdvals(a).tolist()
            cond_a = largest / smallest if smallest > 0 else math.inf  # np.linalg.cond's
            if not cond_a < SINGULARITY_CONDITION_BOUND:
                raise SingularConfigurationError(theta, cond_a, SINGULARITY_CONDITION_BOUND,
                                                 "parallel")
        scale = self.upper_arm_length * self.lower_arm_length
        cond_b = scale / max(min(map(abs, b.tolist())), 1e-300)
        if not cond_b < SINGULARITY_CONDITION_BOUND:
            raise SingularConfigurationError(theta, cond_b, SINGULARITY_CONDITION_BOUND,
                                             "serial")


def _surely_conditioned(rows: list[list[float]]) -> bool:
    """True when a 3x3 matrix's 2-norm condition number is surely below the bound.

    With singular values s1 >= s2 >= s3, s1 s2 s3 = |det| and ||A||_F^2 >= s1^2 + s2^2, so
    ||A||_F^3 / |det| >= (s1^2 + s2^2)^1.5 / (s1^2 s2) cond >= (3^1.5 / 2) cond: the bound
    exceeds cond by a factor of at least 2.6, far beyond the rounding of either side. Far
    from a singularity (the Delta's cond(A) is near 1) it passes in a few float operations;
    elsewhere the singular values decide.
    """
    (a, b, c), (d, e, f), (g, h, i) = rows
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    frobenius2 = a * a + b * b + c * c + d * d + e * e + f * f + g * g + h * h + i * i
    return frobenius2 ** 1.5 < SINGULARITY_CONDITION_BOUND * abs(det)


def _vector(name: str, value: object, what: str) -> np.ndarray:
    """``value`` as three floats, or a ParameterError naming it and saying what was wanted."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, f"three {what}") from None
    if array.shape != (3,):
        raise ParameterError(name, value, f"three {what}")
    return array


def _check_theta(theta: np.ndarray) -> np.ndarray:
    theta = _vector("theta", theta, "angles in rad")
    # A float sum is finite unless an angle is not (an overflow needs |theta| ~ 1e308).
    if not (math.isfinite(sum(theta.tolist())) or np.all(np.isfinite(theta))):
        raise NonFiniteError("theta", f"theta={theta}")
    return theta

