"""The factors a study can vary, each declared once with its meaning, range and effect.

A factor is a key of ``[[sweep]] kind`` and of ``[[grid]]``; a factor that is a setting of
the run (:class:`~delta_pin.simulation.settings.SimulationSettings`: the noise, the period,
the scheme, the sensor and actuator chain) is also a key of ``[nominal]``, and takes its
meaning, unit, range and default from that setting's declaration. The loader, the error
messages, the report's axis labels and the nominal task all derive from :data:`SWEEPS`; a
new factor is one :func:`register_sweep`.

A factor's ``apply(base, level, target, draws, names)`` writes its effect into the plain
values a task is made of (``base``): ``draws`` are the cell's random mismatch jitters
(common to every controller of the cell), ``names`` the choices of a categorical factor
and ``target`` the ``label.parameter`` of a gain axis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..declarations import field_of
from ..simulation.settings import SimulationSettings

Apply = Callable[[dict, float, str, "Draws", tuple[str, ...]], None]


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
        lo, hi: the valid range of a level (an index, for a categorical factor).
        apply: writes a level's effect into a task's values.
        integer: levels are whole numbers.
        needs_robot_parameters: the factor changes masses, so the robot must be given by
            parameters (not a URDF).
        nominal: its key in ``[nominal]`` and the task's field it sets, or None.
        nominal_default: the value of that field when ``[nominal]`` does not give it.
        setting: the field is a :class:`SimulationSettings` field, which a run takes from
            its task.
        choices: for a categorical factor, its choices given the study's trajectory names
            (a level may then be a name; it is kept as the name's index).

    """

    name: str
    meaning: str
    lo: float
    hi: float
    apply: Apply
    integer: bool = False
    needs_robot_parameters: bool = False
    nominal: str | None = None
    nominal_default: object = None
    setting: bool = False
    choices: Callable[[tuple[str, ...]], tuple[str, ...]] | None = None


SWEEPS: dict[str, SweepKind] = {}


def register_sweep(kind: SweepKind) -> SweepKind:
    """Declare a factor (the loader and the report derive from it)."""
    if kind.name in SWEEPS:
        raise ValueError(f"sweep kind {kind.name!r} is declared twice")
    SWEEPS[kind.name] = kind
    return kind


def nominal_factors() -> tuple[SweepKind, ...]:
    """The factors with a ``[nominal]`` key, in declaration order."""
    return tuple(k for k in SWEEPS.values() if k.nominal is not None)


def task_settings() -> tuple[str, ...]:
    """The :class:`SimulationSettings` fields a task carries (its factors' settings)."""
    return tuple(k.nominal for k in SWEEPS.values() if k.setting)


def _set(key: str, integer: bool = False) -> Apply:
    def apply(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
        base[key] = int(level) if integer else level

    return apply


def _choose(key: str) -> Apply:
    def apply(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
        base[key] = names[int(level)]

    return apply


def setting_sweep(name: str, setting: str, integer: bool = False, **kwargs: object
                  ) -> SweepKind:
    """The factor that sets ``SimulationSettings.<setting>``, declared by that field."""
    f = field_of(SimulationSettings, setting)
    unit = f.metadata["unit"]
    meaning = f.metadata["doc"] + ("" if unit == "-" else f" [{unit}]")
    valid = f.metadata["valid"]
    declared = {"nominal": setting, "nominal_default": f.default, "setting": True}
    if isinstance(f.default, str):  # a choice: its levels are indices into the choices
        return SweepKind(name, meaning, 0, len(valid) - 1, _choose(setting), True,
                         choices=lambda names: valid, **declared, **kwargs)
    return SweepKind(name, meaning, valid[0], valid[1], _set(setting, integer), integer,
                     **declared, **kwargs)


def _masses(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
    base["mass_factors"] = tuple(float(x) for x in (1 + level) * (1 + draws.masses))


def _inertias(base: dict, level: float, target: str, draws: Draws, names: tuple) -> None:
    base["inertia_factors"] = tuple(float(x) for x in (1 + level) * (1 + draws.inertias))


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
register_sweep(setting_sweep("noise", "noise_variance"))
register_sweep(setting_sweep("sample_period", "sample_period"))
register_sweep(SweepKind("trajectory", "the reference path (an index into the study's "
                         "trajectories, or its name)", 0, 10_000, _choose("trajectory"),
                         integer=True, nominal="trajectory", nominal_default="circle",
                         choices=lambda names: names))
register_sweep(SweepKind("gain", "one parameter of one controller (the others unchanged)",
                         -1e12, 1e12, _gain))
register_sweep(setting_sweep("scheme", "scheme"))
# The sensor and actuator chain (delta_pin.simulation.chain): its settings' declarations.
register_sweep(setting_sweep("encoder_counts", "encoder_counts", integer=True))
register_sweep(setting_sweep("measurement_delay", "measurement_delay", integer=True))
register_sweep(setting_sweep("torque_limit", "torque_limit"))
register_sweep(setting_sweep("actuator_bandwidth", "actuator_bandwidth"))
# Where the loop runs (compiled or Python): the same records, a check of it as a factor.
register_sweep(setting_sweep("loop", "loop"))

__all__ = ["SWEEPS", "Draws", "SweepKind", "nominal_factors", "register_sweep",
           "setting_sweep", "task_settings"]
