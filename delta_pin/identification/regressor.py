"""The closed chain's dynamics as a linear function of its parameters: tau = W(theta, ...) pi.

The tree's inverse dynamics are linear in each body's ten inertial parameters (mass, first
moments m c, the inertia tensor about the joint frame; Khalil and Dombre, "Modeling,
Identification and Control of Robots", 2002, Ch. 9), and Pinocchio gives the tree's
regressor Y(q, v, a). On the closed chain the tree state is the assembled one: v = S
theta_dot with S the velocity map, and a = S theta_ddot + a0, a0 the passive accelerations
that hold the closures against their drift. The passive joints carry no torque and the
closure forces do no work along S, so the motors' torques are, by virtual work,

    tau = S^T Y(q, v, a) pi + diag(theta_ddot) I_a + tau_F(theta_dot),

with I_a the motors' armature (reflected rotor inertia). The friction law of Section 6 is
linear in its levels gamma1 (Stribeck), gamma4 (Coulomb) and gamma6 (viscous) once its
shape (gamma2, gamma3, gamma5) is fixed; a constant offset per joint (a torque sensor's
bias) may be added. Each joint's friction has its own columns.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import ParameterError
from ..robot.parameters import FrictionParameters

#: Pinocchio's order of a body's ten inertial parameters (about the joint frame).
INERTIAL_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: The friction shape's admissible range [s/rad]: a tanh sharper than this is a sign
#: function at any sampled rate, and a rate of 0 removes the term.
SHAPE_RANGE = (1e-3, 1e4)


@dataclass(frozen=True)
class FrictionShape:
    """The friction law's shape, held fixed in the fit (one value per joint, [s/rad]).

    Attributes:
        gamma2, gamma3: the Stribeck term's two rates; equal rates remove the term (Table I).
        gamma5: the Coulomb term's rate.
        offset: add a constant torque per joint.

    """

    gamma2: tuple[float, ...] = (10.0, 10.0, 10.0)
    gamma3: tuple[float, ...] = (10.0, 10.0, 10.0)
    gamma5: tuple[float, ...] = (50.0, 100.0, 10.0)
    offset: bool = True

    def __post_init__(self) -> None:
        lo, hi = SHAPE_RANGE
        for name in ("gamma2", "gamma3", "gamma5"):
            values = tuple(float(x) for x in getattr(self, name))
            object.__setattr__(self, name, values)
            if len(values) != 3:
                raise ParameterError(f"friction shape {name}", values, "three values, one "
                                                                       "per joint")
            bad = [x for x in values if not (np.isfinite(x) and lo <= x <= hi)]
            if bad:
                raise ParameterError(f"friction shape {name}", values,
                                     f"rates from {lo:g} to {hi:g} s/rad")

    @classmethod
    def of(cls, friction: FrictionParameters, offset: bool = True) -> FrictionShape:
        """The shape of a friction law (its levels are what the fit finds)."""
        return cls(friction.gamma2, friction.gamma3, friction.gamma5, offset)

    def stribeck(self, joint: int) -> bool:
        """True when joint ``joint``'s Stribeck term is not identically zero."""
        return self.gamma2[joint] != self.gamma3[joint]


#: Each friction column as a function of the shape, the joint and its rates (Section 6's law
#: with its levels gamma1, gamma4, gamma6 and an offset taken out).
_FRICTION_COLUMNS = {
    "stribeck": lambda s, i, w: np.tanh(s.gamma2[i] * w) - np.tanh(s.gamma3[i] * w),
    "coulomb": lambda s, i, w: np.tanh(s.gamma5[i] * w),
    "viscous": lambda s, i, w: w,
    "offset": lambda s, i, w: np.ones_like(w),
}


class ClosedChainRegressor:
    """W(theta, theta_dot, theta_ddot), (3, p), with tau = W pi, for a DeltaModel.

    Columns, in order: every moving body's ten inertial parameters (named
    ``link.m``, ``link.mx``, ...), each motor's armature (``armature.motor_1``), then per
    joint the friction levels (``stribeck.1`` when the shape has one, ``coulomb.1``,
    ``viscous.1``) and ``offset.1``.
    """

    def __init__(self, model, shape: FrictionShape | None = None) -> None:
        if not getattr(model, "closures", None):
            raise ParameterError("model", getattr(model, "source", type(model).__name__),
                                 "a closed chain (a Delta with loop closures); a tree's "
                                 "regressor is pin.computeJointTorqueRegressor itself")
        self.model = model
        self.shape = shape or FrictionShape()
        tree = model.model
        self._data = tree.createData()
        links = {}
        for frame in tree.frames:
            if frame.type == pin.FrameType.BODY and frame.parentJoint > 0:
                links.setdefault(frame.parentJoint, frame.name)
        self.bodies = tuple(links.get(j, tree.names[j]) for j in range(1, tree.njoints))
        names = [f"{b}.{p}" for b in self.bodies for p in INERTIAL_NAMES]
        names += [f"armature.{n}" for n in model.actuated_names]
        friction = []
        for i in range(3):
            if self.shape.stribeck(i):
                friction.append(("stribeck", i))
            friction += [("coulomb", i), ("viscous", i)]
            if self.shape.offset:
                friction.append(("offset", i))
        self._friction = tuple(friction)
        names += [f"{kind}.{i + 1}" for kind, i in friction]
        self.names = tuple(names)
        self.n_inertial = 10 * len(self.bodies)

    @property
    def n_parameters(self) -> int:
        """Number of columns p."""
        return len(self.names)

    def parameters(self, friction: FrictionParameters | None = None,
                   offset: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The model's own pi (its bodies, armature) with ``friction``'s levels."""
        tree = self.model.model
        inertial = [tree.inertias[j].toDynamicParameters() for j in range(1, tree.njoints)]
        armature = tree.armature[self.model.idx_act]
        f = friction or FrictionParameters.none()
        levels = {"stribeck": f.gamma1, "coulomb": f.gamma4, "viscous": f.gamma6,
                  "offset": tuple(offset)}
        return np.concatenate([*inertial, armature,
                               [levels[kind][i] for kind, i in self._friction]])

    @property
    def friction_names(self) -> tuple[str, ...]:
        """The friction columns' names (``coulomb.1``, ``viscous.1``, ``offset.1``, ...)."""
        return self.names[self.friction_slice]

    @property
    def friction_slice(self) -> slice:
        """Where the friction columns are."""
        return slice(self.n_inertial + 3, self.n_parameters)

    def friction_columns(self, theta_dot: np.ndarray) -> np.ndarray:
        """The friction block at the rates ``theta_dot``.

        (3, columns) for one sample, (n, 3, columns) for (n, 3) rates.
        """
        w = np.atleast_2d(np.asarray(theta_dot, dtype=float))
        out = np.zeros((len(w), 3, len(self._friction)))
        for c, (kind, i) in enumerate(self._friction):
            out[:, i, c] = _FRICTION_COLUMNS[kind](self.shape, i, w[:, i])
        return out[0] if np.ndim(theta_dot) == 1 else out

    def rows(self, theta: np.ndarray, theta_dot: np.ndarray,
             theta_ddot: np.ndarray) -> np.ndarray:
        """W at one state, (3, p)."""
        model = self.model
        theta = np.asarray(theta, dtype=float)
        theta_dot = np.asarray(theta_dot, dtype=float)
        theta_ddot = np.asarray(theta_ddot, dtype=float)
        q = model.solve_configuration(theta)
        s, jp = model._velocity_map(theta, model._closure_jacobian(q))
        v = s @ theta_dot
        a = s @ theta_ddot
        a[model.idx_pas] -= np.linalg.solve(jp, model._closure_drift(q, v))
        tree_rows = pin.computeJointTorqueRegressor(model.model, self._data, q, v, a)
        return np.hstack([s.T @ tree_rows, np.diag(theta_ddot),
                          self.friction_columns(theta_dot)])

    def stack(self, theta: np.ndarray, theta_dot: np.ndarray,
              theta_ddot: np.ndarray) -> np.ndarray:
        """W over samples (n, 3) each, stacked joint by joint per sample: (3 n, p)."""
        return np.vstack([self.rows(theta[k], theta_dot[k], theta_ddot[k])
                          for k in range(len(theta))])
