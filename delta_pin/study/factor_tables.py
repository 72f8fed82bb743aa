"""A study's axes: ``[[sweep]]`` tables (one factor) and ``[[grid]]`` tables (crossed).

Every factor's key, range and meaning come from its declaration (:data:`SWEEPS`); a gain
axis's range from the controller parameter's declaration.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping

from ..controllers import ControllerSpec
from ..declarations import declared_parameter
from ..exceptions import ConfigError
from ..robot.robot_file import RobotSpec
from .axes import Factor, Sweep
from .sweeps import SWEEPS
from .tables import number, table, unknown

_SWEEP_KEYS = {"kind", "levels", "jitter", "controller", "parameter"}


def choice_index(where: str, kind: str, value: object, names: tuple[str, ...]) -> int:
    """A categorical factor's level given by name or index, as the index of its choice."""
    choices = SWEEPS[kind].choices(names)
    if isinstance(value, str):
        if value not in choices:
            raise ConfigError(where, f"unknown {kind} {value!r}; expected one of "
                                     f"{list(choices)}")
        return choices.index(value)
    return int(number(where, value, 0, len(choices) - 1, integer=True))


def level_label(kind: str, level: float, names: tuple[str, ...]) -> str:
    """A level as a report shows it: a categorical factor's choice, or the number."""
    factor = SWEEPS[kind]
    return factor.choices(names)[int(level)] if factor.choices else f"{level:g}"


def _levels(where: str, kind: str, values: object, names: tuple[str, ...],
            gain_field: dataclasses.Field | None = None) -> tuple[float, ...]:
    if not isinstance(values, list) or not values:
        raise ConfigError(where, "a non-empty list of levels")
    sweep = SWEEPS[kind]
    out = []
    for j, x in enumerate(values):
        at = f"{where}[{j}]"
        if sweep.choices is not None:
            x = choice_index(at, kind, x, names)
        elif gain_field is not None:
            lo, hi = gain_field.metadata["valid"]
            unit = gain_field.metadata["unit"]
            if isinstance(x, bool) or not isinstance(x, int | float) or not (
                    math.isfinite(x) and lo <= x <= hi):
                raise ConfigError(at, f"{x!r} is outside [{lo:g}, {hi:g}] {unit} for "
                                      f"{gain_field.name}")
        else:
            number(at, x, sweep.lo, sweep.hi, integer=sweep.integer)
        out.append(float(x))
    return tuple(out)


def _gain_target(where: str, gain: Mapping, specs: Mapping[str, ControllerSpec],
                 labels: tuple[str, ...]) -> tuple[str, dataclasses.Field]:
    label = gain.get("controller")
    if label not in labels:
        raise ConfigError(f"{where}.controller", f"{label!r}; expected one of the study's "
                                                 f"controllers {list(labels)}")
    spec = specs[label]
    declaration = spec.declaration
    parameter = gain.get("parameter")
    if declaration is None:
        raise ConfigError(f"{where}.parameter", f"{spec.kind} declares no parameters to sweep "
                                                "(give the factory a 'parameters' dataclass)")
    f = declared_parameter(declaration, parameter, f"{where}.parameter")
    if isinstance(f.default, bool | str):
        raise ConfigError(f"{where}.parameter", f"{parameter!r} is not a number")
    return label, f


def _check_robot_for(where: str, kind: str, robot: RobotSpec) -> None:
    if SWEEPS[kind].needs_robot_parameters and not robot.by_parameters:
        raise ConfigError(where, f"a {kind} sweep changes masses: it needs [robot] parameters, "
                                 "not a URDF")


def parse_sweeps(raw: object, names: tuple[str, ...], specs: Mapping[str, ControllerSpec],
                 labels: tuple[str, ...], robot: RobotSpec) -> list[Sweep]:
    """The ``[[sweep]]`` tables: one axis each, one factor along it."""
    if not isinstance(raw, list):
        raise ConfigError("sweep", "a list of [[sweep]] tables")
    sweeps = []
    for i, sw in enumerate(raw):
        where = f"sweep[{i}]"
        sw = table(where, sw)
        unknown(where, sw, _SWEEP_KEYS)
        kind = sw.get("kind")
        if kind not in SWEEPS:
            raise ConfigError(f"{where}.kind", f"unknown sweep {kind!r}; expected one of "
                                               f"{sorted(SWEEPS)}")
        _check_robot_for(f"{where}.kind", kind, robot)
        jitter = float(number(f"{where}.jitter", sw.get("jitter", 0.05), 0.0, 0.5))
        if kind == "gain":
            label, f = _gain_target(where, sw, specs, labels)
            levels = _levels(f"{where}.levels", kind, sw.get("levels"), names, f)
            target = f"{label}.{f.name}"
            unit = "" if f.metadata["unit"] == "-" else f" [{f.metadata['unit']}]"
            sweeps.append(Sweep(f"gain-{label}-{f.name}", levels, jitter,
                                tuple(((kind, lv, target),) for lv in levels), (),
                                f"{label}: {f.metadata['doc']}{unit}"))
            continue
        for key in ("controller", "parameter"):
            if key in sw:
                raise ConfigError(f"{where}.{key}", "only for kind = 'gain'")
        levels = _levels(f"{where}.levels", kind, sw.get("levels"), names)
        labels_ = (tuple(level_label(kind, v, names) for v in levels)
                   if SWEEPS[kind].choices else ())
        sweeps.append(Sweep(kind, levels, jitter, labels=labels_))
    return sweeps


def parse_grids(raw: object, names: tuple[str, ...], specs: Mapping[str, ControllerSpec],
                labels: tuple[str, ...], robot: RobotSpec) -> list[Sweep]:
    """The ``[[grid]]`` tables: one axis each, its cells the full factorial of its factors."""
    if not isinstance(raw, list):
        raise ConfigError("grid", "a list of [[grid]] tables")
    grids = []
    for i, grid in enumerate(raw):
        where = f"grid[{i}]"
        grid = table(where, grid)
        unknown(where, grid, set(SWEEPS) | {"jitter"})
        axes: list[list[Factor]] = []
        for key, value in grid.items():
            if key == "jitter":
                continue
            _check_robot_for(f"{where}.{key}", key, robot)
            if key == "gain":
                for j, g in enumerate(value if isinstance(value, list) else [value]):
                    at = f"{where}.gain" + (f"[{j}]" if isinstance(value, list) else "")
                    g = table(at, g)
                    unknown(at, g, {"controller", "parameter", "levels"})
                    label, f = _gain_target(at, g, specs, labels)
                    levels = _levels(f"{at}.levels", "gain", g.get("levels"), names, f)
                    axes.append([("gain", lv, f"{label}.{f.name}") for lv in levels])
            else:
                levels = _levels(f"{where}.{key}", key, value, names)
                axes.append([(key, lv, "") for lv in levels])
        if not axes:
            raise ConfigError(where, f"no factors; give sweep kinds as keys ({sorted(SWEEPS)})")
        cells = tuple(itertools.product(*axes))
        jitter = float(number(f"{where}.jitter", grid.get("jitter", 0.05), 0.0, 0.5))

        def text(factor: Factor) -> str:
            kind, level, target = factor
            return f"{target or kind}={level_label(kind, level, names)}"

        grids.append(Sweep(f"grid{i}", tuple(float(k) for k in range(len(cells))), jitter,
                           cells, tuple(", ".join(text(f) for f in cell) for cell in cells),
                           "cell: " + " × ".join(
                               (target or kind) for kind, _, target in (a[0] for a in axes))))
    return grids
