"""The exact closed-chain plant: Pinocchio's constrained dynamics plus joint friction.

The state is the whole tree's (q, v); all joints are one-dof, so q_dot = v. One control
period with the torque held is integrated by classical RK4 on ``pin.constraintDynamics``
(closures at acceleration level, no Baumgarte terms), and after every step the state is
projected back onto the closures: one Newton step on the passive coordinates, then
v_p = -J_p^-1 J_a theta_dot at the corrected configuration.

Friction refinement. The Coulomb term g4 tanh(g5 w) turns over within |w| < 1/g5 (0.01
rad/s for Table I's joint 2), and with the paper's measurement noise the PD's torque jumps
push the rates through that band in tens of microseconds, far below a useful fixed step.
So a step whose RK4 stage rates come within ``band / g5`` of zero on any actuated joint, or
change sign, is redone as ``refine`` steps of a fixed finer size; a joint whose friction has
no sharp term (g4 = 0 and no Stribeck term: none, or viscous only) never asks for it.
Halving both steps is the convergence test (docs/explanation/simulator.md,
tests/test_simulation.py).

This module is the reference implementation; :mod:`delta_pin.simulation.native` runs the
same scheme in C++ and the tests hold the two to round-off.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..exceptions import NonFiniteError
from ..robot.model import DeltaModel, require_regular_tree, tree_is_regular
from ..robot.parameters import FrictionParameters
from .chain import applied_torque
from .multirate import FRICTION_BAND, MultirateScheme
from .outcome import PeriodOutcome

__all__ = ["ClosedChainPlant", "PeriodOutcome", "RK4Plant", "require_regular_tree",
           "sharp_rates", "tree_is_regular"]


def sharp_rates(friction: FrictionParameters) -> np.ndarray:
    """Per joint, the steepest rate constant of the friction law [s/rad] (0 if none)."""
    g1, g2, g3, g4, g5, _ = (np.array(getattr(friction, f"gamma{k}")) for k in range(1, 7))
    sharp = np.where(g4 > 0, g5, 0.0)
    stribeck = g1 * np.abs(g2 - g3) > 0
    return np.where(stribeck, np.maximum(sharp, np.maximum(g2, g3)), sharp)


class RK4Plant:
    """RK4 with friction refinement over a control period; subclasses give the dynamics.

    Subclasses set ``model``, ``friction``, ``_act`` (the actuated velocity indices) and
    implement :meth:`acceleration`, :meth:`project` and :meth:`platform_position`.
    """

    def _init_friction(self, friction: FrictionParameters) -> None:
        self.friction = friction
        self._sharp = sharp_rates(friction)
        self.refined_steps = 0

    def friction_torque(self, theta_dot: np.ndarray) -> np.ndarray:
        """tau_F at the actuated rates [N m] (Section 6 friction law, the parameters' own)."""
        return self.friction.torque(theta_dot)

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations under actuated torques ``tau`` minus friction."""
        raise NotImplementedError

    def project(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The state put back on the constraints, and the residual before [m]."""
        raise NotImplementedError

    def platform_position(self, q: np.ndarray) -> np.ndarray:
        """The platform (or end-effector) point at ``q`` [m]."""
        raise NotImplementedError

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float,
             a1: np.ndarray | None = None, band: float = 0.0, lag: tuple | None = None,
             t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, bool]:
        """One RK4 step of length ``h`` [s], ``t0`` [s] into the period.

        ``a1`` reuses a known first stage. The torque is ``tau`` held, or under an actuator
        ``lag`` its value at each stage's time
        (:func:`~delta_pin.simulation.chain.applied_torque`). Returns q, v and whether a
        stage rate touched the friction band (only when ``band`` > 0).
        """
        acc = self.acceleration
        half = 0.5 * h
        t1, t2, t4 = (applied_torque(tau, lag, t0 + x) for x in (0.0, half, h))
        k1 = acc(q, v, t1) if a1 is None else a1
        v2 = v + half * k1
        k2 = acc(q + half * v, v2, t2)
        v3 = v + half * k2
        k3 = acc(q + half * v2, v3, t2)
        v4 = v + h * k3
        k4 = acc(q + h * v3, v4, t4)
        sixth = h / 6.0
        v5 = v + sixth * (k1 + 2.0 * (k2 + k3) + k4)
        in_band = False
        if band > 0:
            w = np.array([v, v2, v3, v4, v5])[:, self._act]
            crosses = (w.min(axis=0) < 0) & (w.max(axis=0) > 0)
            near = np.min(np.abs(w), axis=0) * self._sharp < band
            # Only a joint with a sharp friction term has a band to resolve.
            in_band = bool(np.any((crosses | near) & (self._sharp > 0)))
        return q + sixth * (v + 2.0 * (v2 + v3) + v4), v5, in_band

    def advance(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                substeps: int, refine: int = 1, band: float = FRICTION_BAND,
                lag: tuple | None = None) -> PeriodOutcome:
        """One control period with ``tau`` held (or followed through an actuator ``lag``).

        RK4 steps of period / substeps, each redone as ``refine`` steps when it touches the
        friction band (``refine`` > 1), and each followed by the projection onto the
        closures; the residual returned is the largest found before a projection.
        """
        a1 = self.acceleration(q, v, applied_torque(tau, lag, 0.0))
        h = period / substeps
        use_band = band if refine > 1 else 0.0
        worst = 0.0
        for s in range(substeps):
            known = a1 if s == 0 else None
            q1, v1, in_band = self.step(q, v, tau, h, known, use_band, lag, s * h)
            if in_band:
                self.refined_steps += 1
                q1, v1 = q, v
                for r in range(refine):
                    q1, v1, _ = self.step(q1, v1, tau, h / refine, known if r == 0 else None,
                                          lag=lag, t0=s * h + r * (h / refine))
            q, v, before = self.project(q1, v1)
            worst = max(worst, before)
        return PeriodOutcome(q, v, a1, worst, math.nan, self.platform_position(q))


class ClosedChainPlant(RK4Plant, MultirateScheme):
    """Forward dynamics and integration of a :class:`DeltaModel` with joint friction.

    ``advance`` runs the RK4 scheme above, ``advance_multirate`` the multirate scheme of
    :mod:`delta_pin.simulation.multirate`.

    Args:
        model: the robot (its closures, masses and armature).
        friction: the joints' friction (Table I by default).

    """

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None) -> None:
        require_regular_tree(model)
        self.model = model
        self._init_friction(friction or FrictionParameters())
        self._pin_model = model.model
        self._data = model.constraint_data_tree
        self._cms = model.constraint_models
        self._cds = model.constraint_datas
        self._prox = model.proximal_settings
        self._tau = np.zeros(model.model.nv)
        self._act = model.idx_act
        self._pas = model.idx_pas

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Tree accelerations under actuated torques ``tau`` minus friction."""
        self._tau[self._act] = tau - self.friction_torque(v[self._act])
        return pin.constraintDynamics(self._pin_model, self._data, q, v, self._tau, self._cms,
                                      self._cds, self._prox)

    def closure_terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The closure residual (9) [m] and its Jacobian d phi / dv (9, nv) at ``q``."""
        jac = self.model._closure_jacobian(q)
        return self.model._residual_from_data(), jac

    def closure_residual(self, q: np.ndarray) -> float:
        """Norm of the closure residual at ``q`` [m]."""
        return float(np.linalg.norm(self.model._closure_residual(q)))

    def project(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Put (q, v) back on the closures at the same actuated (theta, theta_dot).

        One Newton step on the passive coordinates (the drift after a period is ~1e-11 m,
        so one step reaches round-off), then the velocity map at the corrected
        configuration. Returns the projected q, v and the residual found before projecting
        [m].
        """
        model = self.model
        jac = model._closure_jacobian(q)
        r = model._residual_from_data()
        before = float(np.linalg.norm(r))
        q = q.copy()
        v = v.copy()
        q[self._pas] -= np.linalg.solve(jac[:, self._pas], r)
        jac = model._closure_jacobian(q)
        v[self._pas] = -np.linalg.solve(jac[:, self._pas], jac[:, self._act] @ v[self._act])
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise NonFiniteError("plant state", f"theta={q[self._act]}")
        return q, v, before

    def platform_position(self, q: np.ndarray) -> np.ndarray:
        """Platform centre at ``q`` [m]."""
        pin.framesForwardKinematics(self.model.model, self.model.data, q)
        return self.model.data.oMf[self.model.platform_frame].translation.copy()
