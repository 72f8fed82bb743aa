"""The one place where delta-pin's errors live.

Every error derives from :class:`DeltaPinError`, carries the offending value and says what
was expected, so a caller can catch the family or one member.
"""

from __future__ import annotations

from collections.abc import Sequence


class DeltaPinError(Exception):
    """Base class of every error raised by delta-pin."""


class ParameterError(DeltaPinError, ValueError):
    """A parameter is out of its valid range.

    Attributes:
        name: the parameter's name.
        value: the value that was given.

    """

    def __init__(self, name: str, value: object, expected: str) -> None:
        self.name = name
        self.value = value
        super().__init__(f"{name}={value!r} is invalid: expected {expected}")


class ModelError(DeltaPinError):
    """A robot description is unusable; the message names the element at fault.

    Attributes:
        element: the URDF element (or model part) at fault.

    """

    def __init__(self, element: str, problem: str) -> None:
        self.element = element
        super().__init__(f"{element}: {problem}")


class UnreachableError(DeltaPinError):
    """A Cartesian point lies outside the workspace.

    Attributes:
        point: the platform position that was asked for [m].
        arm: index (1, 2 or 3) of the first arm that cannot reach it.

    """

    def __init__(self, point: Sequence[float], arm: int, detail: str = "") -> None:
        self.point = tuple(float(x) for x in point)
        self.arm = arm
        where = ", ".join(f"{x:.6g}" for x in self.point)
        extra = f" ({detail})" if detail else ""
        super().__init__(f"platform position p=({where}) m is unreachable by arm {arm}{extra}")


class AssemblyError(DeltaPinError):
    """The closed chain cannot be assembled at the given actuated angles.

    Attributes:
        theta: the actuated angles [rad].

    """

    def __init__(self, theta: Sequence[float], detail: str) -> None:
        self.theta = tuple(float(x) for x in theta)
        where = ", ".join(f"{x:.6g}" for x in self.theta)
        super().__init__(f"theta=({where}) rad cannot be assembled: {detail}")


class SingularConfigurationError(DeltaPinError):
    """A configuration is at or too near a kinematic singularity.

    Attributes:
        theta: the actuated angles [rad].
        condition_number: the condition number that exceeded the bound.
        bound: the bound it was compared with.

    """

    def __init__(self, theta: Sequence[float], condition_number: float, bound: float,
                 which: str) -> None:
        self.theta = tuple(float(x) for x in theta)
        self.condition_number = float(condition_number)
        self.bound = float(bound)
        where = ", ".join(f"{x:.6g}" for x in self.theta)
        super().__init__(
            f"theta=({where}) rad is too near a {which} singularity: condition number "
            f"{condition_number:.3g} exceeds the bound {bound:.3g}"
        )


class NonFiniteError(DeltaPinError, FloatingPointError):
    """A computation produced NaN or infinity; the message names the quantity."""

    def __init__(self, quantity: str, inputs: str = "") -> None:
        self.quantity = quantity
        extra = f" for {inputs}" if inputs else ""
        super().__init__(f"{quantity} is not finite{extra}")


class SimulationError(DeltaPinError):
    """A closed-loop run had to stop early; what was logged up to then is kept.

    Attributes:
        time: simulated time at which the run stopped [s].
        partial: the partial result logged until then (a ``SimulationResult``), or None.

    """

    def __init__(self, time: float, reason: str, partial: object | None = None) -> None:
        self.time = float(time)
        self.reason = reason
        self.partial = partial
        super().__init__(f"simulation stopped at t={time:.6g} s: {reason}")


class TrajectoryError(DeltaPinError):
    """A reference trajectory is unusable (for instance it leaves the workspace).

    Attributes:
        time: the first bad time [s].

    """

    def __init__(self, time: float, reason: str) -> None:
        self.time = float(time)
        super().__init__(f"reference trajectory is invalid at t={time:.6g} s: {reason}")


class KernelUnavailable(DeltaPinError):
    """The compiled kernel could not be built or loaded; the message says why."""


class ConfigError(DeltaPinError, ValueError):
    """A study file is invalid; the message names the key.

    Attributes:
        key: the key at fault (``controllers.mine.bandwidth``, ``sweep[0].levels``, ...).

    """

    def __init__(self, key: str, problem: str) -> None:
        self.key = key
        super().__init__(f"{key}: {problem}")


class LogError(DeltaPinError, ValueError):
    """A log is unusable; the message names the column and the first bad row.

    Attributes:
        column: the column at fault (or None).
        row: the first bad data row, counted from 0 (or None).

    """

    def __init__(self, message: str, column: str | None = None, row: int | None = None) -> None:
        self.column = column
        self.row = row
        where = []
        if column is not None:
            where.append(f"column {column!r}")
        if row is not None:
            where.append(f"data row {row}")
        prefix = ", ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class ResultFileError(DeltaPinError, ValueError):
    """A saved run (its ``.npz`` or ``.json``) that cannot be read; names the file and why.

    Attributes:
        path: the damaged file.

    """

    def __init__(self, path: object, problem: str) -> None:
        self.path = path
        super().__init__(f"{path}: {problem}; expected a run saved by delta-pin "
                         "(SimulationResult.save, or reproduce's runs/)")


class IdentificationError(DeltaPinError, ValueError):
    """A log that cannot identify what was asked, or a fit that no robot can hold.

    Too short, poorly excited or saturated; nothing is written as fitted.
    """


class StudyInterrupted(DeltaPinError):
    """A study was stopped by a signal or lost its cluster; what finished is stored.

    Attributes:
        exit_status: the conventional status for the cause (130 for SIGINT, 143 for
            SIGTERM, 2 for a lost cluster).
        stored: how many records the folder holds.

    """

    def __init__(self, message: str, exit_status: int, stored: int) -> None:
        self.exit_status = exit_status
        self.stored = stored
        super().__init__(message)


class FolderBusy(DeltaPinError):
    """Another process holds a study folder; the message names it and its process id."""
