"""Computed-torque control (feedback linearisation with a model), exact or wrong.

tau = M(theta) (theta_ddot_d + K_d (theta_dot_d - w) + K_p (theta_d - theta)) + C w + G
      + tau_F(w),

with theta measured and w its filtered derivative (the same N s / (s + N) as the PD: the
controller sees only angles). The gains in acceleration units give the closed loop the
PD's nominal poles: I s^2 + k_d s + k_p = 0 becomes s^2 + K_d s + K_p = 0 with K_p = k_p / I
and K_d = k_d / I.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..declarations import param
from ..kernel.reduced_terms import compiled_terms
from ..observers.base import diagonal_inertia
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from .base import Controller, DirtyDerivative, declares_native, gains_dict
from .context import ControllerContext
from .pd import PDGains
from .registry import ControllerKind, register_kind


class ComputedTorqueController(Controller):
    """Feedback linearisation with ``model`` and ``friction`` as the controller's model.

    Args:
        model: the controller's model of the robot (the plant's own for the best case, or
            a wrong one: other masses, the lumped model, ...).
        friction: the controller's friction model; None assumes no friction.
        pd: PD gains whose poles the loop copies, with the derivative filter.
        known_inertia: the I that converts the PD gains to acceleration units; the model's
            own when None.

    """

    name = "computed_torque"

    def __init__(self, model: DeltaModel, friction: FrictionParameters | None = None,
                 pd: PDGains | None = None, known_inertia: np.ndarray | None = None) -> None:
        super().__init__()
        self.model = model
        self.friction = friction
        self.pd = (pd or PDGains()).pd_gains()
        diag = diagonal_inertia(model.known_inertia if known_inertia is None else known_inertia)
        self.kp = np.asarray(self.pd.kp) / diag
        self.kd = np.asarray(self.pd.kd) / diag
        self._rate: DirtyDerivative  # set by reset()
        self._terms = None  # the compiled terms, once reset() has built them

    def reset(self, sample_period: float) -> None:
        self._rate = DirtyDerivative(self.pd.n, sample_period, self.pd.discretisation)
        self._terms = compiled_terms(self.model)  # fresh: no warm start carries between runs

    def model_terms(self, theta: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The model's M and C w + G at (theta, w): compiled when the kernel is there."""
        if self._terms is not None:
            return self._terms(theta, w)
        mass, coriolis, grav = self.model.dynamics(theta, w)
        return mass, coriolis + grav

    def update(self, t: float, theta: np.ndarray, theta_d: np.ndarray,
               theta_dot_d: np.ndarray, theta_ddot_d: np.ndarray) -> np.ndarray:
        w = self._rate.update(theta)
        mass, h = self.model_terms(theta, w)
        a_cmd = theta_ddot_d + self.kd * (theta_dot_d - w) + self.kp * (theta_d - theta)
        tau = mass @ a_cmd + h
        if self.friction is not None:
            tau = tau + self.friction.torque(w)
        self.telemetry = {"theta_dot_hat": w.copy()}
        return tau

    def native_computed_torque(self) -> dict[str, object] | None:
        if not declares_native(self, ComputedTorqueController) or self._terms is None:
            return None
        friction = self.friction
        return {"model": self._terms._kernel.handle, "kp": self.kp.tolist(),
                "kd": self.kd.tolist(), "fa": self._rate._a, "fb": self._rate._b,
                "friction": None if friction is None else [
                    np.broadcast_to(g, (3,)).tolist() for g in friction._arrays],
                "stribeck": bool(friction is not None and friction._stribeck),
                "assemble": lambda theta: self.model.full_state(theta).q,
                "nv": self.model.model.nv}

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "pd": gains_dict(self.pd),
                "model": {"source": self.model.source, "mass_model": self.model.mass_model,
                          "parameters": None if self.model.parameters is None
                          else self.model.parameters.as_dict()},
                "friction": None if self.friction is None else self.friction.as_dict(),
                "kp_per_s2": self.kp.tolist(), "kd_per_s": self.kd.tolist()}


@dataclass(frozen=True)
class ComputedTorqueParameters(PDGains):
    """Computed torque: the PD's poles in acceleration units, through a model."""

    model: str = param("belief", "-", ("exact", "belief", "lumped"),
                       "the model it knows: the plant's own, the controller's belief "
                       "(sweeps make it wrong), or the paper's lumped model of the belief")
    friction: str = param("belief", "-", ("exact", "belief", "none"),
                          "the friction it compensates: the plant's, the robot's declared "
                          "one (sweeps do not change it), or none")


#: What each ``model`` choice gives the controller.
_MODELS = {"exact": lambda ctx: ctx.plant_model, "belief": lambda ctx: ctx.model,
           "lumped": lambda ctx: ctx.belief_model("lumped")}
#: What each ``friction`` choice gives the controller.
_FRICTIONS = {"exact": lambda ctx: ctx.plant_friction, "belief": lambda ctx: ctx.friction,
              "none": lambda ctx: None}


def _build(context: ControllerContext, p: ComputedTorqueParameters) -> Controller:
    return ComputedTorqueController(_MODELS[p.model](context), _FRICTIONS[p.friction](context),
                                    pd=p)


# Computed torque's outer loop has K_p = k_p / I and K_d = k_d / I: tuning k_p and k_d on a
# log scale searches its natural frequency sqrt(K_p) and damping K_d / (2 sqrt(K_p)).
register_kind(ControllerKind("computed_torque", "feedback linearisation with a model, exact "
                             "or wrong", ComputedTorqueParameters, _build, ("kp", "kd")))
