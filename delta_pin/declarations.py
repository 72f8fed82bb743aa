"""Parameters declared once: a frozen dataclass field carries its unit, range and meaning.

A law's parameter dataclass (:class:`~delta_pin.controllers.pd.PDGains`,
:class:`~delta_pin.observers.super_twisting.ObserverGains`, ...) declares each field with
:func:`param`. Everything else derives from that declaration: a study file's table is
checked against it (:func:`check_parameters`), the documentation's tables are generated from
it (:func:`parameters_markdown`) and every error names the key, the value and the declared
range. A kind that exposes a field of another law under its own name, or with another
default, takes it with :func:`declared`, so the unit, range and meaning stay in one place.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

from .exceptions import ConfigError

_MISSING = dataclasses.MISSING


def param(default: object, unit: str, valid: tuple, doc: str, scale: str = "linear",
          tune: tuple[float, float] | None = None) -> dataclasses.Field:
    """A declared field: its default, unit, valid range ``(lo, hi)`` or choices, meaning.

    ``valid`` is ``(lo, hi)`` (inclusive) for a number, a tuple of strings for a choice, or
    ``(False, True)`` for a flag. ``tune`` is the range a tuner searches (inside ``valid``)
    and ``scale`` (``linear`` or ``log``) how it searches it; a parameter without ``tune``
    cannot be tuned.

    Raises:
        ValueError: for a tuning range outside ``valid`` or an unknown scale (a mistake in
            the declaration, found when the module is imported).

    """
    if tune is not None and not (valid[0] <= tune[0] < tune[1] <= valid[1]):
        raise ValueError(f"tuning range {tune} is outside the valid range {valid}")
    if scale not in ("linear", "log"):
        raise ValueError(f"scale {scale!r}; expected linear or log")
    return dataclasses.field(default=default, metadata={
        "unit": unit, "valid": valid, "doc": doc, "scale": scale, "tune": tune})


def declared(owner: type, name: str, default: object = _MISSING,
             tune: tuple[float, float] | None | object = _MISSING) -> dataclasses.Field:
    """The field ``name`` of the declaration ``owner``, as a field of another declaration.

    Its unit, range and meaning are ``owner``'s; ``default`` and ``tune`` may be set anew
    (a kind that starts with the adaptive gain off, say).
    """
    f = field_of(owner, name)
    metadata = dict(f.metadata)
    if tune is not _MISSING:
        metadata["tune"] = tune
    return param(f.default if default is _MISSING else default, metadata["unit"],
                 metadata["valid"], metadata["doc"], metadata["scale"], metadata["tune"])


def field_of(declaration: type, name: str) -> dataclasses.Field:
    """The declared field ``name`` of ``declaration``.

    Raises:
        KeyError: when ``declaration`` has no declared field of that name.

    """
    for f in dataclasses.fields(declaration):
        if f.name == name and "unit" in f.metadata:
            return f
    raise KeyError(f"{declaration.__name__} declares no parameter {name!r}")


def declared_fields(declaration: type) -> tuple[dataclasses.Field, ...]:
    """The fields of ``declaration`` made with :func:`param` (others are internal)."""
    return tuple(f for f in dataclasses.fields(declaration) if "unit" in f.metadata)


def tunable(declaration: type) -> tuple[str, ...]:
    """The parameters of ``declaration`` that carry a tuning range."""
    return tuple(f.name for f in declared_fields(declaration)
                 if f.metadata.get("tune") is not None)


def check_value(where: str, f: dataclasses.Field, value: object) -> object:
    """``value`` for the declared field ``f`` (a number as a float), or a ConfigError."""
    valid, unit = f.metadata["valid"], f.metadata["unit"]
    units = "" if unit == "-" else f" {unit}"
    if isinstance(f.default, bool):
        if not isinstance(value, bool):
            raise ConfigError(where, f"{value!r} is not true or false")
        return value
    if isinstance(f.default, str):
        if value not in valid:
            raise ConfigError(where, f"{value!r}; expected one of {list(valid)}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, f"{value!r} is not a number{units}")
    lo, hi = valid
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(where, f"{value!r} is outside [{lo:g}, {hi:g}]{units}")
    return float(value)


def check_parameters(declaration: type, table: Mapping[str, object], where: str) -> object:
    """``table`` as an instance of the ``declaration`` dataclass, or a ConfigError."""
    fields = {f.name: f for f in declared_fields(declaration)}
    values = {}
    for key, value in table.items():
        if key not in fields:
            raise ConfigError(f"{where}.{key}", f"unknown parameter; expected one of "
                                                f"{sorted(fields)}")
        values[key] = check_value(f"{where}.{key}", fields[key], value)
    try:
        return declaration(**values)
    except ValueError as exc:  # a check in the dataclass itself (ParameterError included)
        raise ConfigError(where, str(exc)) from None


def declared_parameter(declaration: type, name: str, where: str) -> dataclasses.Field:
    """The field ``name`` of a declaration, or a ConfigError listing the fields."""
    fields = {f.name: f for f in declared_fields(declaration)}
    if name not in fields:
        raise ConfigError(where, f"{name!r} is not a parameter; expected one of {sorted(fields)}")
    return fields[name]


def valid_text(f: dataclasses.Field) -> str:
    """The declared range of ``f`` as text: ``[lo, hi]``, the choices, or the flag."""
    valid = f.metadata["valid"]
    if isinstance(f.default, bool):
        return "true, false"
    if isinstance(f.default, str):
        return ", ".join(valid)
    return f"[{valid[0]:g}, {valid[1]:g}]"


def default_text(f: dataclasses.Field) -> str:
    """The default of ``f`` as a study file writes it."""
    if isinstance(f.default, bool):
        return str(f.default).lower()
    if isinstance(f.default, float):
        return f"{f.default:g}"
    return str(f.default)


def parameters_markdown(declarations: Iterable[tuple[str, type]]) -> str:
    """A Markdown table of ``(name, declaration)`` pairs' parameters.

    A parameter shared by several (same name, default and meaning) is one row naming each
    that has it, ``all`` when every one does.
    """
    pairs = list(declarations)
    rows: dict[tuple, list] = {}
    for name, declaration in pairs:
        for f in declared_fields(declaration):
            key = (f.name, repr(f.default), f.metadata["doc"], f.metadata["unit"])
            rows.setdefault(key, [f, []])[1].append(name)
    lines = ["| kinds | parameter | default | unit | valid | meaning |",
             "|---|---|---|---|---|---|"]
    for f, names in rows.values():
        who = "all" if len(names) == len(pairs) else ", ".join(f"`{k}`" for k in names)
        doc = f.metadata["doc"].replace("|", "\\|")
        lines.append(f"| {who} | `{f.name}` | {default_text(f)} | {f.metadata['unit']} | "
                     f"{valid_text(f)} | {doc} |")
    return "\n".join(lines) + "\n"
