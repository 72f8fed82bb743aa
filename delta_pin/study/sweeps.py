"""The factors a study can vary, each declared once with its meaning, range and effect.

A factor's ``apply(base, level, target, draws, names)`` writes its effect into the plain
values a task is made of (``base``): ``draws`` are the cell's random mismatch jitters
(common to every controller of the cell), ``names`` the study's trajectory names and
``target`` the ``label.parameter`` of a gain axis. The loader, the error messages and the
report's axis labels derive from :data:`SWEEPS`; a new factor is one :func:`register_sweep`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Draws:
    """The random jitters of one cell and replicate: masses (4) and inertias (3) [-]."""

    masses: np.ndarray
    inertias: np.ndarray


@dataclass(frozen=True)
class SweepKind:
    """A factor of a study.

    Attributes:
        name: its key in ``[[sweep]] kind`` and in ``[[grid]]``.
        meaning: what a level means, with its unit (the report's axis label).
        lo, hi: the valid range of a level.
        integer: levels are whole numbers.
        apply: writes a level's effect into a task's values.
        needs_robot_parameters: the factor changes masses, so the robot must be given by
            parameters (not a URDF).

    """

    name: str
    meaning: str
    lo: float
    hi: float
    apply: Callable[[dict, float, str, Draws, tuple[str, ...]], None]
    integer: bool = False
    needs_robot_parameters: bool = False


SWEEPS: dict[str, SweepKind] = {}


def register_sweep(kind: SweepKind) -> SweepKind:
    """Declare a factor (the loader and the report derive from it)."""
    if kind.name in SWEEPS:
        raise ValueError(f"sweep kind {kind.name!r} is declared twice")
    SWEEPS[kind.name] = kind
    return kind


def _set(key: str) -> Callable[[dict, float, str, Draws, tuple[str, ...]], None]:
    def apply(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
        base[key] = level

    return apply


def _masses(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
    base["mass_factors"] = tuple(float(x) for x in (1 + level) * (1 + draws.masses))


def _inertias(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
    base["inertia_factors"] = tuple(float(x) for x in (1 + level) * (1 + draws.inertias))


def _trajectory(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
    base["trajectory"] = names[int(level)]


def _gain(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
    label, _, parameter = target.partition(".")
    base["gains"] = tuple(g for g in base.get("gains", ()) if g[:2] != (label, parameter)) + (
        (label, parameter, float(level)),)


register_sweep(SweepKind("payload", "mass added to the plant's platform, unknown to the "
                         "controllers [kg]", 0, 5, _set("payload"), needs_robot_parameters=True))
register_sweep(SweepKind("mass", "relative error of the controller's link and platform masses "
                         "[-]", -0.9, 3, _masses, needs_robot_parameters=True))
register_sweep(SweepKind("friction", "factor on the plant's friction [-]", 0, 10,
                         _set("friction_factor")))
register_sweep(SweepKind("inertia", "relative error of the known inertia I the estimators "
                         "use [-]", -0.9, 3, _inertias))
register_sweep(SweepKind("noise", "variance of the angle noise [rad^2]", 0, 1e-2,
                         _set("noise_variance")))
register_sweep(SweepKind("sample_period", "control period [s]", 1e-4, 2e-2,
                         _set("sample_period")))
register_sweep(SweepKind("trajectory", "the reference path (an index into the study's "
                         "trajectories, or its name)", 0, 10_000, _trajectory, integer=True))
register_sweep(SweepKind("gain", "one parameter of one controller (the others unchanged)",
                         -1e12, 1e12, _gain))
