"""Checks shared by the study file's tables: numbers in range, known keys, tables."""

from __future__ import annotations

import math
from collections.abc import Mapping

from ..exceptions import ConfigError


def number(where: str, value: object, lo: float, hi: float, integer: bool = False) -> float:
    """``value`` if it is a number in [lo, hi] (an integer if asked), or a ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, f"{value!r} is not a number")
    if integer and not isinstance(value, int):
        raise ConfigError(where, f"{value!r} is not an integer")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(where, f"{value!r} is outside [{lo:g}, {hi:g}]")
    return value


def unknown(where: str, table: Mapping, allowed: set[str]) -> None:
    """Refuse the first key of ``table`` that is not in ``allowed``, naming those that are."""
    extra = sorted(set(table) - allowed)
    if extra:
        raise ConfigError(f"{where}.{extra[0]}" if where else extra[0],
                          f"unknown key; expected one of {sorted(allowed)}")


def table(where: str, value: object) -> Mapping:
    """``value`` if it is a table, or a ConfigError."""
    if not isinstance(value, Mapping):
        raise ConfigError(where, "must be a table")
    return value
