"""A reference: what a run follows, in joint space on the run's sample times.

:class:`Trajectory` is the contract: anything that gives a :class:`JointReference` at
given times through a robot's kinematics. A Cartesian path maps through the inverse
kinematics (:mod:`.cartesian`); a joint path recorded by a robot is sampled directly
(:mod:`.joint`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..robot.kinematics import DeltaGeometry


class Trajectory(ABC):
    """A reference a run follows: its name, its record, and its joint reference."""

    name: str = "trajectory"

    def describe(self) -> dict[str, object]:
        """Parameters for records."""
        return {"name": self.name}

    def bind(self, geometry: DeltaGeometry) -> Trajectory:
        """This trajectory with anything left to the robot (a default centre) filled in."""
        return self

    @abstractmethod
    def reference(self, geometry: DeltaGeometry, t: np.ndarray) -> JointReference:
        """The joint reference at times ``t`` through ``geometry``.

        Raises:
            TrajectoryError: naming the first time the reference is unreachable or
                singular; nothing is run before every sample has been checked.

        """

    def initial_theta(self, geometry: DeltaGeometry) -> np.ndarray | None:
        """Where the robot starts, at rest [rad]; None: the run's own start (theta = 0)."""
        return None


@dataclass(frozen=True)
class JointReference:
    """Joint references on a time grid, with the Cartesian path they came from.

    Attributes:
        t: times (n,) [s].
        p, p_dot, p_ddot: platform reference (n, 3) [m, m/s, m/s^2].
        theta, theta_dot, theta_ddot: joint reference (n, 3) [rad, rad/s, rad/s^2].

    """

    t: np.ndarray
    p: np.ndarray
    p_dot: np.ndarray
    p_ddot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray




def joint_reference(trajectory: Trajectory, geometry: DeltaGeometry,
                    t: np.ndarray) -> JointReference:
    """The joint reference of ``trajectory`` at times ``t`` through ``geometry``.

    Raises:
        TrajectoryError: naming the first time at which the reference is unreachable or
            singular; nothing is run before every sample has been checked.

    """
    return trajectory.reference(geometry, t)
