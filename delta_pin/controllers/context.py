"""What a controller may know when it is built for one run."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..exceptions import ConfigError
from ..robot.model import DeltaModel
from ..robot.parameters import DeltaParameters, FrictionParameters


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may know when it is built for one run.

    The sample period is not here: a run hands it to :meth:`Controller.reset`, the one
    place every controller learns it.

    Attributes:
        known_inertia: I (3, 3) [kg m^2] the estimators use (the belief's, jittered by an
            ``inertia`` sweep).
        belief_parameters: the controller's belief of the robot's parameters (``mass``
            sweeps make it wrong), or None for a robot given by a URDF.
        friction: the belief's friction (the robot's declared one).
        plant_model: the plant's exact model (for computed torque "exact" only).
        plant_friction: the plant's friction.
        belief_urdf: the robot's URDF text when it was given by a file.

    ``model`` is the belief as a :class:`DeltaModel`, built on first use.

    """

    known_inertia: np.ndarray
    belief_parameters: DeltaParameters | None
    friction: FrictionParameters
    plant_model: DeltaModel
    plant_friction: FrictionParameters
    belief_urdf: str | None = None

    @cached_property
    def model(self) -> DeltaModel:
        """The controller's belief of the robot (distributed masses)."""
        return self.belief_model("distributed")

    @cached_property
    def model_dynamics(self):
        """The belief's reduced dynamics, fast: the kernel's where it is available.

        ``dynamics(theta, theta_dot)`` (M, C theta_dot, G), ``mass_matrix(theta)``,
        ``gravity(theta)`` and ``coriolis_matrix(theta, theta_dot)``, as
        :class:`DeltaModel` has them: from the compiled kernel (about 25 µs a call;
        the same values to round-off) when it can be built, else the model itself
        (Pinocchio from Python, milliseconds a call). For a controller that needs the
        robot's dynamics every sample (a gravity compensation, say).
        """
        from ..kernel.reduced_terms import served_dynamics

        return served_dynamics(self.model)

    def belief_model(self, mass_model: str) -> DeltaModel:
        """The belief with the ``distributed`` or ``lumped`` mass model."""
        if self.belief_parameters is not None:
            return DeltaModel.from_parameters(self.belief_parameters, mass_model)
        if mass_model == "lumped":
            raise ConfigError("robot.urdf", "a robot given by a URDF has no lumped model; "
                                            "give [robot] parameters for computed torque "
                                            "'lumped'")
        return DeltaModel(self.belief_urdf or "", source="robot.urdf")
