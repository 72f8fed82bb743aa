"""A study's closed loop on a candidate robot: what instrumental variables simulate.

IDIM-IV (:func:`delta_pin.identification.payload.identify_payload_iv`) builds its
instruments on the angles of the identified robot run in the log's own closed loop. A study
file declares that loop once (its robot, the controller's gains, the path, the period and
the sensor/actuator chain), so :class:`StudyLoop` runs a study's controller at its nominal
point, noise off, with the candidate's payload and friction, from the log's first angles at
rest, sampled at the log's instants.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError
from ..io.logs import JointLog
from ..robot.parameters import FrictionParameters
from .config import StudyConfig
from .execution import simulate_task
from .tasks import nominal_task


@dataclass(frozen=True)
class StudyLoop:
    """The closed loop of ``label`` in ``config`` for ``samples`` samples of its period.

    It starts at rest at ``start`` [rad] (a log's first angles; None: where the study's path
    starts its runs).

    Called with a payload [kg] and a friction law, it returns the noise-free log (t, angles,
    torques) of the study's robot carrying that payload under the controller's gains
    (:class:`~delta_pin.identification.payload.ClosedLoop`).

    Raises:
        ParameterError: for a label that is not one of the study's controllers, or fewer
            than 2 samples.

    """

    config: StudyConfig
    label: str
    samples: int
    start: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.label not in self.config.controllers:
            raise ParameterError("--controller", self.label,
                                 f"one of the study's controllers {list(self.config.controllers)}")
        if self.samples < 2:
            raise ParameterError("samples", self.samples, "at least 2")

    @property
    def sample_period(self) -> float:
        """The study's nominal sample period [s]."""
        return nominal_task(self.config, self.label, self.config.seed, "loop").sample_period

    def check_instants(self, t: np.ndarray) -> None:
        """Refuse a log not sampled at this loop's period from 0 (or from its first instant).

        Raises:
            ParameterError: naming the log's step and the study's period.

        """
        steps = np.diff(np.asarray(t, dtype=float))
        period = self.sample_period
        if not np.allclose(steps, period, rtol=1e-6, atol=0):
            raise ParameterError("--loop", self.config.name,
                                 f"a study whose sample period ({period:g} s) is the log's "
                                 f"step ({float(np.median(steps)):g} s)")

    def __call__(self, payload_mass: float, friction: FrictionParameters) -> JointLog:
        task = dataclasses.replace(
            nominal_task(self.config, self.label, self.config.seed, f"iv-{self.label}"),
            payload=float(payload_mass), noise_variance=0.0,
            duration=self.samples * self.sample_period)
        result, _ = simulate_task(task, self.config.setup, friction=friction,
                                  initial_theta=self.start)
        n = self.samples  # a run of n periods may log one instant more; the caller checks n
        return JointLog(np.asarray(result.t)[:n], np.asarray(result.theta)[:n],
                        np.asarray(result.tau)[:n],
                        source=f"study {self.config.name!r}, controller {self.label!r}, "
                               f"payload {payload_mass:g} kg, noise off")
