"""The multirate scheme: exact slow terms at three nodes, friction at every fine stage.

The actuated joints of the closed chain move by

    theta_dd = alpha(q, v) + K(q) (tau - f(theta_dot)),

where alpha (the accelerations with no actuation and no friction) and K (their response to
a unit actuated torque, the inverse of the reduced mass matrix) are the node at (q, v),
and f is the friction law of Section 6. Here the node comes from Pinocchio's
``constraintDynamics`` and three solves with the factorisation it leaves; the compiled
kernel computes the same node in the closures' null space (the tree's mass matrix and bias
forces from one world-frame pass, projected on dq/dtheta), at two thirds of a
constraintDynamics call, and the tests hold the two to 1e-12 relative. alpha and K are
costly and vary slowly; f is cheap and sharp (its Coulomb term turns over within
|w| < 1/g5, and under the paper's noise the rates cross zero hundreds of times a second).
So each interval of the control period is integrated as:

1. predict the middle (s = 1/2) with alpha and K frozen at the start; evaluate them there;
2. predict the end with them linear through the start and middle; evaluate them there;
3. integrate the whole interval again with them quadratic in time through the three nodes;
4. assemble the end state on the closures (Newton on the passive joints at the new theta,
   then the velocity map) and evaluate alpha and K there: that node starts the next
   interval and gives the next sample's theta_ddot (the logged true zeta) exactly. An
   interval costs three node evaluations. (Reusing the predicted end node
   instead saves one and integrates as well, but the logged theta_ddot would then be that
   of the predicted state, 1e-4 N m off in zeta: not a ground truth.)

The multistep variant (``extrapolate``, ``SimulationSettings.scheme = "multistep"``) costs
one node an interval: alpha and K are taken quadratic in time through the exact nodes at the
starts of this interval and of the two before it (s = -2, -1, 0), extrapolated over the
interval as an Adams-Bashforth method extrapolates a rate, and the interval is integrated
once (the corrector's pass, refined in the band). The passive guess takes the tree terms
linear through the last two starts; the end is assembled and evaluated as above, so the
logged theta_ddot stays exact at the logged state. The history is kept only while each
period starts where the last one ended, at the same interval; elsewhere, and for the first
two intervals, the three-node interval runs. Where the torque is smooth the extrapolation
is far below the friction passes' error (the open-loop replay: the same 4e-9 rad as the
three-node scheme at 2 ms); where it jumps every sample, alpha's slope jumps with it and the
extrapolation's error is second order in the interval (a PD run: 4e-7 rad over 1 s at 1 ms,
against 3e-9), so it is not the default.

Every pass is fixed-step RK4 on the six reduced states (theta, theta_dot) with the friction
evaluated at every stage. In the corrector, a step that touches the friction band (as in
the RK4 scheme of :mod:`delta_pin.simulation.plant`) and moves some g5 w by more than
``resolution`` is redone as enough equal steps, up to ``refine``, that each moves it by about
that much; the predictor is not refined,
since its path only places the nodes and its error enters at second order. The tree's
passive joints are not integrated at all, so the closures hold to the Newton tolerance
(1e-14 m) by construction. Halving the interval (``SimulationSettings.substeps``) is the
convergence test.

Measured on the noisy 5 s PD run against RK4 at 7.8 us steps (docs/explanation/simulator.md):
theta differs by 3e-8 rad, and halving the interval moves theta(5 s) by 4e-8 rad.

This is the reference implementation; the compiled kernel (``_plant_kernel.cpp``,
``dp_plant_advance_multirate``) runs the same steps and the tests hold the two to
round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import NonFiniteError
from .chain import applied_torque
from .outcome import PeriodOutcome

ASSEMBLY_TOLERANCE = 1e-14  # closure residual at which Newton stops [m]
MAX_NEWTON = 6
# The friction passes' defaults, for the plants here and SimulationSettings alike.
FRICTION_STEPS = 4  # fine RK4 steps an interval
FRICTION_REFINE = 16  # at most this many steps for one that touches the band
FRICTION_BAND = 3.0  # the band is |w| < FRICTION_BAND / g5 (tanh is 0.995 at its edge)
FRICTION_RESOLUTION = 0.5  # a refined step moves g5 w by about this at most
# The multistep variant's cap: its error is its extrapolation's (1e-5 rad on the noisy paper
# run against 2.6e-7 for the three-node scheme), and capping the refinement at 8 instead of
# 16 changes it by under 10% in every case measured, where under the paper's noise it
# multiplies the three-node scheme's by 9 to 13 (docs/explanation/simulator.md, "The
# multistep's refinement cap").
MULTISTEP_REFINE = 8


@dataclass(frozen=True)
class Node:
    """The slow terms at one state.

    Attributes:
        a: tree accelerations with no actuation and no friction (nv,) [rad/s^2, m/s^2].
        K: tree accelerations per unit actuated torque (nv, 3).

    """

    a: np.ndarray
    K: np.ndarray


class MultirateScheme:
    """The multirate period for a plant with constrained dynamics and friction.

    The host class provides ``_pin_model``, ``_data``, ``_cms``, ``_cds``, ``_prox``,
    ``_act``, ``_pas``, ``_sharp``, ``friction_torque``, ``closure_terms`` (residual and
    Jacobian) and ``platform_position``.
    """

    _node_cache: tuple[np.ndarray, np.ndarray, Node] | None = None
    # The actuator lag of the period being advanced, and the start of its interval [s] and
    # the interval [s]: the torque at stage s is applied_torque(tau, lag, t0 + s h).
    _lag: tuple | None = None
    _lag_t0 = 0.0
    _lag_h = 0.0
    # The multistep variant's memory: the interval of the last period and the nodes at the
    # two interval starts before the state it ended at (the node cache's).
    _history: tuple[float, list[Node]] | None = None

    def node(self, q: np.ndarray, v: np.ndarray) -> Node:
        """The node at (q, v), exactly: one constraintDynamics and its factorisation."""
        nv = self._pin_model.nv
        a = pin.constraintDynamics(self._pin_model, self._data, q, v, np.zeros(nv), self._cms,
                                   self._cds, self._prox).copy()
        chol = self._data.constraint_chol
        nc = chol.constraintDim()
        rhs = np.zeros((nc + nv, 3))
        rhs[nc + self._act, np.arange(3)] = 1.0
        return Node(a, chol.solve(rhs)[nc:].copy())

    def _rate(self, slow: list[tuple[float, np.ndarray, np.ndarray]], tau: np.ndarray,
              s: float, y: np.ndarray) -> np.ndarray:
        alpha = k = 0.0
        for si, a, kk in slow:  # Lagrange's interpolation through the nodes
            w = math.prod((s - sj) / (si - sj) for sj, _, _ in slow if sj != si)
            alpha, k = alpha + w * a, k + w * kk
        applied = (tau if self._lag is None
                   else applied_torque(tau, self._lag, self._lag_t0 + s * self._lag_h))
        g = applied - self.friction_torque(y[3:6])
        return np.concatenate([y[3:6], alpha + k @ g, g, y[6:9], s * g, y[12:15]])

    def _rk4(self, slow, tau, h, s0, ds, y):
        """One RK4 step of the reduced state: y, and the actuated rates at its five stages."""
        dt = h * ds
        k1 = self._rate(slow, tau, s0, y)
        y2 = y + 0.5 * dt * k1
        k2 = self._rate(slow, tau, s0 + 0.5 * ds, y2)
        y3 = y + 0.5 * dt * k2
        k3 = self._rate(slow, tau, s0 + 0.5 * ds, y3)
        y4 = y + dt * k3
        k4 = self._rate(slow, tau, s0 + ds, y4)
        y5 = y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return y5, np.array([y[3:6], y2[3:6], y3[3:6], y4[3:6], y5[3:6]])

    def _touches(self, w: np.ndarray, band: float) -> tuple[bool, float]:
        """Whether stage rates ``w`` (5, 3) touch the band; the largest spread of sharp_i w_i."""
        crosses = (w.min(axis=0) < 0) & (w.max(axis=0) > 0)
        near = np.min(np.abs(w), axis=0) * self._sharp < band
        # Only a joint with a sharp friction term has a band to resolve.
        in_band = bool(np.any((crosses | near) & (self._sharp > 0)))
        return in_band, float(np.max(self._sharp * (w.max(axis=0) - w.min(axis=0))))

    def _fine_pass(self, slow, tau, h, sa, sb, steps, y, refinement=None):
        """RK4 over s in [sa, sb] in about ``steps`` steps an interval.

        ``refinement`` = (refine, band, resolution) redoes a step that touches the band as
        up to ``refine`` steps (the corrector's pass); the predictor's passes have none.
        Returns y and the number of steps refined.
        """
        n = max(1, round(steps * (sb - sa)))
        ds = (sb - sa) / n
        refined = 0
        for i in range(n):
            s0 = sa + i * ds
            y1, w = self._rk4(slow, tau, h, s0, ds, y)
            if refinement is not None:
                refine, band, resolution = refinement
                in_band, turn = self._touches(w, band)
                nr = min(refine, math.ceil(turn / resolution)) if in_band else 1
                if nr > 1:
                    y1 = y
                    for r in range(nr):
                        y1, _ = self._rk4(slow, tau, h, s0 + r * ds / nr, ds / nr, y1)
                    refined += 1
            y = y1
        return y, refined

    def _tree_predict(self, q0, v0, start: Node, middle: Node | None, h, s, y):
        t = s * h
        v = v0 + t * start.a + start.K @ y[6:9]
        q = q0 + t * v0 + (0.5 * t * t) * start.a + start.K @ y[9:12]
        if middle is not None:
            a_slope = 2.0 * (middle.a - start.a)
            k_slope = 2.0 * (middle.K - start.K)
            v = v + (t * t / (2.0 * h)) * a_slope + k_slope @ y[12:15]
            q = q + (t * t * t / (6.0 * h)) * a_slope + k_slope @ y[15:]
        q[self._act] = y[0:3]
        v[self._act] = y[3:6]
        return q, v

    def _past_nodes(self, q: np.ndarray, v: np.ndarray, h: float) -> list[Node]:
        """The nodes at the two interval starts before (q, v), oldest first.

        They are kept if (q, v) is where the last multistep period ended, with intervals of
        ``h``; else there are none, and the history starts again.
        """
        hist, cache = self._history, self._node_cache
        if (hist is None or cache is None or hist[0] != h or not np.array_equal(cache[0], q)
                or not np.array_equal(cache[1], v)):
            return []
        return list(hist[1])

    def assemble(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(q, v) on the closures at the actuated (theta, theta_dot) they hold.

        Newton on the passive coordinates from q's, until the residual is below
        ``ASSEMBLY_TOLERANCE`` (at most ``MAX_NEWTON`` steps), then the velocity map at the
        final configuration. Returns q, v and the closure residual of the result [m].
        """
        q, v = q.copy(), v.copy()
        pas, act = self._pas, self._act
        steps = 0
        while True:
            r, jac = self.closure_terms(q)
            residual = float(np.linalg.norm(r))
            if residual <= ASSEMBLY_TOLERANCE or steps == MAX_NEWTON or not math.isfinite(residual):
                break
            q[pas] -= np.linalg.solve(jac[:, pas], r)
            steps += 1
        v[pas] = -np.linalg.solve(jac[:, pas], jac[:, act] @ v[act])
        return q, v, residual

    def advance_multirate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                          intervals: int = 1, steps: int = FRICTION_STEPS,
                          refine: int = FRICTION_REFINE, band: float = FRICTION_BAND,
                          resolution: float = FRICTION_RESOLUTION,
                          extrapolate: bool = False, lag: tuple | None = None) -> PeriodOutcome:
        """One control period with ``tau`` held, in ``intervals`` intervals (module doc).

        Under an actuator ``lag`` the torque at every fine stage is the lag's
        (:func:`~delta_pin.simulation.chain.applied_torque`): the lag is integrated exactly.

        ``extrapolate`` takes the slow terms of an interval from the exact nodes at the
        starts of it and of the two intervals before it (the multistep variant, one node an
        interval; module doc), where the state continues the last period's end at the same
        interval; elsewhere, and for the first two intervals, the three-node interval runs.
        The residual returned is the closure residual of the assembled end state [m].
        """
        tau = np.asarray(tau)
        cache = self._node_cache
        if cache is not None and np.array_equal(cache[0], q) and np.array_equal(cache[1], v):
            start = cache[2]
        else:
            start = self.node(q, v)
        act = self._act
        a_start = start.a + start.K @ (applied_torque(tau, lag, 0.0)
                                       - self.friction_torque(v[act]))
        h = period / intervals
        self._lag, self._lag_h = lag, h
        worst = 0.0
        refined = 0
        past = self._past_nodes(q, v, h) if extrapolate else []
        refinement = (refine, band, resolution) if band > 0 else None  # refine = 1: none redone
        for interval in range(intervals):
            self._lag_t0 = interval * h
            y0 = np.concatenate([q[act], v[act], np.zeros(12)])
            slow = [(0.0, start.a[act], start.K[act])]
            if len(past) == 2:  # the multistep interval: one node, at its assembled end
                slow = [(-2.0, past[0].a[act], past[0].K[act]),
                        (-1.0, past[1].a[act], past[1].K[act]), slow[0]]
                y, n = self._fine_pass(slow, tau, h, 0.0, 1.0, steps, y0, refinement)
                # The passive guess: the tree terms linear through the last interval's start
                # and this one's (as the node at s = 1/2 would give them; Newton does the rest).
                ahead = Node(1.5 * start.a - 0.5 * past[1].a, 1.5 * start.K - 0.5 * past[1].K)
                q1, v1 = self._tree_predict(q, v, start, ahead, h, 1.0, y)
            else:  # the three-node interval
                y, _ = self._fine_pass(slow, tau, h, 0.0, 0.5, steps, y0)
                middle = self.node(*self._tree_predict(q, v, start, None, h, 0.5, y))
                slow.append((0.5, middle.a[act], middle.K[act]))
                y, _ = self._fine_pass(slow, tau, h, 0.5, 1.0, steps, y)
                q1, v1 = self._tree_predict(q, v, start, middle, h, 1.0, y)
                end = self.node(q1, v1)
                slow.append((1.0, end.a[act], end.K[act]))
                y, n = self._fine_pass(slow, tau, h, 0.0, 1.0, steps, y0, refinement)
                q1[act], v1[act] = y[0:3], y[3:6]
            q, v, residual = self.assemble(q1, v1)
            if not np.isfinite(np.concatenate([q, v])).all():
                raise NonFiniteError("plant state", f"theta={q[act]}")
            worst = max(worst, residual)
            refined += n
            if extrapolate:
                past = [*past, start][-2:]
            start = self.node(q, v)
        self._node_cache = (q.copy(), v.copy(), start)
        self._history = (h, past)  # no nodes unless extrapolating
        self._lag = None
        self.refined_steps += refined
        return PeriodOutcome(q, v, a_start, worst, math.nan, self.platform_position(q))
