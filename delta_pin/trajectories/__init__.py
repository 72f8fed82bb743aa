"""References a run follows: Cartesian paths mapped through the kinematics, joint paths.

Add a Cartesian path by subclassing :class:`CartesianTrajectory` (its ``evaluate``); any
other reference by subclassing :class:`Trajectory` (its ``reference``).
"""

from .base import JointReference, Trajectory, joint_reference
from .cartesian import (
    CartesianTrajectory,
    Circle,
    PickAndPlace,
    SampledPath,
    Waypoints,
    minimum_jerk,
)
from .files import read_mat_path
from .joint import JointPath, joint_sinusoid

__all__ = ["CartesianTrajectory", "Circle", "JointPath", "JointReference", "PickAndPlace",
           "SampledPath", "Trajectory", "Waypoints", "joint_reference", "joint_sinusoid",
           "minimum_jerk", "read_mat_path"]
