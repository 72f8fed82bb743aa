"""The paper's dynamic model (Section 2, Codourey's lumped masses) in closed form.

Written without Pinocchio so that it can check the Pinocchio path. Each lower arm's mass
is split 2/3 to its elbow and 1/3 to the platform; rods carry no rotational inertia:

    M = (m_p + m_b) J^T J + I,     C theta_dot = (m_p + m_b) J^T J_dot theta_dot,
    G = -(m_p + m_b) J^T [0, 0, -g] - g L_a (m_a/2 + m_e + 2/3 m_b) cos(theta).

The gravity term of the upper arms uses the corrected gamma m = L_a (m_a/2 + m_e + 2/3 m_b)
(docs/reading-the-paper.md, errata "G, gamma"; the printed gamma reduces to L_a/2).
"""

from __future__ import annotations

import numpy as np

from .kinematics import DeltaGeometry, _check_theta
from .parameters import DeltaParameters


class CodoureyModel:
    """Closed-form reduced dynamics of the lumped-mass Delta (Section 2)."""

    def __init__(self, params: DeltaParameters | None = None) -> None:
        self.params = params or DeltaParameters()
        self.geometry = DeltaGeometry.from_parameters(self.params)

    @property
    def translating_mass(self) -> float:
        """m_p + m_b (plus payload): the platform and 1/3 of each of three lower arms [kg]."""
        return self.params.moving_platform_mass + self.params.lower_arm_mass

    @property
    def arm_gravity_moment(self) -> float:
        """The arm gravity moment gamma m = L_a (m_a/2 + m_e + 2/3 m_b) [kg m].

        docs/reading-the-paper.md, errata "G, gamma".
        """
        p = self.params
        if p.uniform_arms:  # the rod's centre at L_a / 2: the same floats as ever
            return p.upper_arm_length * (p.upper_arm_mass / 2 + p.elbow_mass
                                         + 2.0 / 3.0 * p.lower_arm_mass)
        # An arm of given mass distribution: its own first moment m_a c for m_a L_a / 2.
        return (p.upper_arm_mass * p.upper_arm_com_distance
                + p.upper_arm_length * (p.elbow_mass + 2.0 / 3.0 * p.lower_arm_mass))

    def dynamics(self, theta: np.ndarray, theta_dot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M (3, 3), C theta_dot (3,), G (3,) of Section 2 at (theta, theta_dot)."""
        theta = _check_theta(theta)
        theta_dot = _check_theta(theta_dot)
        p = self.geometry.forward_kinematics(theta)
        jac = self.geometry.jacobian(theta, p)
        drift = self.geometry.jacobian_drift(theta, theta_dot, p)
        m = self.translating_mass
        g = self.params.gravity
        mass = m * jac.T @ jac + self.params.known_inertia_matrix  # Section 2, M
        coriolis = m * jac.T @ drift  # Section 2, C = J^T (m_p + m_b) J_dot
        grav = (-jac.T @ (m * np.array([0.0, 0.0, -g]))  # Section 2, G (errata on gamma)
                - self.arm_gravity_moment * g * np.cos(theta))
        return mass, coriolis, grav

    def forward_dynamics(self, theta: np.ndarray, theta_dot: np.ndarray, tau: np.ndarray
                         ) -> np.ndarray:
        """theta_ddot of Eq. (1) without friction."""
        mass, coriolis, grav = self.dynamics(theta, theta_dot)
        return np.linalg.solve(mass, np.asarray(tau, dtype=float) - coriolis - grav)
