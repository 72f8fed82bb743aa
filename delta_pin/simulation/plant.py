"""The exact closed-chain plant: Pinocchio's constrained dynamics plus joint friction.

The state is the whole tree's (q, v). Between control samples it is integrated by classical
fourth-order Runge-Kutta on ``pin.constraintDynamics`` (closures at acceleration level, no
Baumgarte terms); after every sample it is projected back onto the closures (one Newton
step on the passive coordinates, then v_p = -J_p^-1 J_a theta_dot), so the closure
residual stays at round-off. All joints are one-dof, so q_dot = v.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..exceptions import NonFiniteError
from ..model import DeltaModel
from ..parameters import FrictionParameters


class ClosedChainPlant:
    """Forward dynamics and integration of a :class:`DeltaModel` with joint friction.

    Args:
        model: the robot (its closures, masses and armature).
        friction: the joints' friction (Table I by default).
    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None) -> None:
        self.model = model
        self.friction = friction or FrictionParameters()
        self._pin_model = model.model
        self._data = model.constraint_data_tree
        self._cms = model.constraint_models
        self._cds = model.constraint_datas
        self._prox = model.proximal_settings
        self._tau = np.zeros(model.model.nv)
        self._act = model.idx_act
        self._pas = model.idx_pas
        g = [np.array(getattr(self.friction, f"gamma{k}")) for k in range(1, 7)]
        self._stribeck = bool(np.any(g[0] * np.abs(g[1] - g[2]) > 0))
        self._g = g

    def friction_torque(self, theta_dot: np.ndarray) -> np.ndarray:
        """tau_F at the actuated rates [N m] (Section 6 friction law)."""
        g1, g2, g3, g4, g5, g6 = self._g
        tau = g4 * np.tanh(g5 * theta_dot) + g6 * theta_dot
        if self._stribeck:
            tau += g1 * (np.tanh(g2 * theta_dot) - np.tanh(g3 * theta_dot))
        return tau

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Tree accelerations under actuated torques ``tau`` minus friction."""
        self._tau[self._act] = tau - self.friction_torque(v[self._act])
        return pin.constraintDynamics(self._pin_model, self._data, q, v, self._tau, self._cms,
                                      self._cds, self._prox)

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float,
             a1: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of length ``h`` [s] with ``tau`` held; ``a1`` reuses a known stage."""
        acc = self.acceleration
        k1 = acc(q, v, tau) if a1 is None else a1
        half = 0.5 * h
        v2 = v + half * k1
        k2 = acc(q + half * v, v2, tau)
        v3 = v + half * k2
        k3 = acc(q + half * v2, v3, tau)
        v4 = v + h * k3
        k4 = acc(q + h * v3, v4, tau)
        sixth = h / 6.0
        return (q + sixth * (v + 2.0 * (v2 + v3) + v4),
                v + sixth * (k1 + 2.0 * (k2 + k3) + k4))

    def closure_residual(self, q: np.ndarray) -> float:
        """Norm of the closure residual at ``q`` [m]."""
        return float(np.linalg.norm(self.model._closure_residual(q)))

    def project(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Put (q, v) back on the closures at the same actuated (theta, theta_dot).

        One Newton step on the passive coordinates and the velocity map share one
        factorisation of J_p: after a step the drift is O(h^5), so the step is ~1e-13 m and
        J_p's change from it is below round-off. Conditioning is not checked here (the
        simulator checks it every few samples). Returns the projected q, v and the residual
        found before projecting [m].
        """
        model = self.model
        jac = model._closure_jacobian(q)
        r = model._residual_from_data()
        before = float(np.linalg.norm(r))
        rhs = np.column_stack([r, jac[:, self._act] @ v[self._act]])
        sol = np.linalg.solve(jac[:, self._pas], rhs)
        q = q.copy()
        v = v.copy()
        q[self._pas] -= sol[:, 0]
        v[self._pas] = -sol[:, 1]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise NonFiniteError("plant state", f"theta={q[self._act]}")
        return q, v, before

    def platform_position(self) -> np.ndarray:
        """Platform centre at the last projected configuration [m]."""
        return self.model.data.oMf[self.model.platform_frame].translation.copy()

    def stiffness_step_bound(self) -> float:
        """Largest stable RK4 step for the friction's stiffness alone [s].

        The friction slope d tau_F / d w over the smallest diagonal of M(theta = 0) gives
        the fastest decay rate lambda; RK4 is stable on the real axis for h lambda < 2.78.
        """
        mass, _, _ = self.model.dynamics(np.zeros(3), np.zeros(3))
        lam = float(np.max(self.friction.max_slope() / np.diag(mass)))
        return math.inf if lam == 0 else 2.78 / lam
