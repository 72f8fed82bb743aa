"""A production log to identify from: a pick-and-place cycle under PD, as a robot records it.

A robot in production logs what its drive reports, the time, the encoder angles and the
torques commanded, while it does its work: no excitation designed for identification, no
rates, no accelerations. :func:`simulate_production` makes such a log on an exact plant
(the truth known), for the known-robot fit (:mod:`.payload`) and its benchmark.
"""

from __future__ import annotations

import numpy as np

from ..controllers.pd import PDController
from ..io.logs import JointLog
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from ..simulation.settings import SimulationSettings
from ..simulation.simulator import simulate
from ..trajectories import PickAndPlace, joint_reference


def simulate_production(plant: DeltaModel, friction: FrictionParameters, duration: float,
                        noise_variance: float = 0.0, seed: int = 0,
                        trajectory: PickAndPlace | None = None,
                        sample_period: float = 1e-3, true_angles: bool = False) -> JointLog:
    """The log (t, measured angles, commanded torques) of ``plant`` cycling under PD.

    The paper's PD gains along :class:`PickAndPlace` (the Adept cycle by default), with
    encoder noise of ``noise_variance`` [rad^2]; the plant carries ``friction``.
    ``true_angles`` logs the plant's own angles instead (the controller still saw the
    noisy ones): a diagnostic that separates what the noise does in the loop from what it
    does in the log.
    """
    settings = SimulationSettings(duration=duration, sample_period=sample_period,
                                  noise_variance=noise_variance, seed=seed)
    reference = joint_reference(trajectory or PickAndPlace(), plant.geometry,
                                settings.times())
    settings = SimulationSettings(duration=duration, sample_period=sample_period,
                                  noise_variance=noise_variance, seed=seed,
                                  initial_theta=tuple(float(x) for x in reference.theta[0]))
    run = simulate(plant, PDController(), reference, settings, friction,
                   label="pick and place")
    theta = run.theta if true_angles else run.theta_measured
    return JointLog(run.t, np.asarray(theta), np.asarray(run.tau),
                    source="a simulated pick-and-place cycle under PD")
