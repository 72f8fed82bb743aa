"""The library calls behind ``delta-pin excite`` and ``delta-pin identify``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from ..trajectories import Circle, joint_reference
from .excitation import (
    ExcitationDesign,
    ExcitationSettings,
    design_excitation,
    regressor_condition,
    write_trajectory,
)
from .fit import structure
from .regressor import ClosedChainRegressor, FrictionShape


@dataclass(frozen=True)
class WrittenExcitation:
    """A designed excitation and where it was written.

    Attributes:
        design: the optimised trajectory and its figures.
        trajectory_csv: the trajectory (t, x, y, z) a study or a robot can follow.
        design_json: the design's coefficients, limits and conditioning.
        circle_condition: the base regressor's condition number on the paper's circle, for
            comparison.

    """

    design: ExcitationDesign
    trajectory_csv: Path
    design_json: Path
    circle_condition: float


def designed_excitation(model: DeltaModel, friction: FrictionParameters,
                        settings: ExcitationSettings):
    """The excitation designed for ``model``, with what it was designed on.

    Returns the regressor (at ``friction``'s shape), its base parameters and the design.
    """
    regressor = ClosedChainRegressor(model, FrictionShape.of(friction))
    base = structure(regressor)
    return regressor, base, design_excitation(regressor, base, friction, settings)


def write_excitation(model: DeltaModel, friction: FrictionParameters,
                     settings: ExcitationSettings, duration: float, sample_period: float,
                     out: str | Path) -> WrittenExcitation:
    """Design the excitation of ``model`` and write it as ``out`` (CSV) and its JSON."""
    regressor, base, design = designed_excitation(model, friction, settings)
    path = write_trajectory(design.trajectory, duration, sample_period, out)
    t = np.arange(settings.samples) * 2.0 / settings.samples
    circle = joint_reference(Circle(), model.geometry, t)
    circle_cond = regressor_condition(regressor, base, circle.theta, circle.theta_dot,
                                      circle.theta_ddot)
    info = {"trajectory": design.trajectory.as_dict(), "duration_s": duration,
            "condition_number": design.condition_number,
            "condition_number_paper_circle": circle_cond,
            "base_parameters": base.rank,
            "peak_velocity_rad_s": design.peak_velocity.tolist(),
            "peak_torque_n_m": design.peak_torque.tolist(),
            "position_range_rad": design.position_range.tolist(), "limits": design.limits,
            "evaluations": design.evaluations}
    meta = path.with_suffix(".json")
    meta.write_text(json.dumps(info, indent=2) + "\n")
    return WrittenExcitation(design, path, meta, circle_cond)
