"""Joint logs from anyone's robot or simulator: reading, checking, writing.

A log is CSV (a header row, then one row per sample) or NPZ with the columns ``t``,
``theta_1..n``, ``tau_1..n`` and optionally ``theta_dot_1..n``, ``theta_ddot_1..n`` and
``zeta_hat_1..n``, in SI units (s, rad, N m). Everything is checked before anything is
computed, and an error names the column and the first bad row (data rows counted from 0;
in a CSV, data row k is line k + 2).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exceptions import DeltaPinError

#: Angles beyond this are taken for degrees or counts, not radians [rad].
ANGLE_LIMIT_RAD = 2.0 * math.pi
#: Largest relative deviation of a time step from the median step.
TIME_SPACING_REL = 1e-6
_GROUPS = ("theta", "tau", "theta_dot", "theta_ddot", "zeta_hat")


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


@dataclass(frozen=True)
class JointLog:
    """A checked log: arrays of shape (n_samples,) for t and (n_samples, n_joints) else."""

    t: np.ndarray
    theta: np.ndarray
    tau: np.ndarray
    theta_dot: np.ndarray | None = None
    theta_ddot: np.ndarray | None = None
    zeta_hat: np.ndarray | None = None
    source: str = ""

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.theta.shape[1]

    @property
    def dt(self) -> float:
        """The (regular) sample period [s]."""
        return float(np.median(np.diff(self.t)))


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise LogError(f"no such log file {path}")
    if path.suffix.lower() == ".npz":
        with np.load(path) as data:
            columns = {}
            for key in data.files:
                arr = np.asarray(data[key])
                if arr.ndim != 1:
                    raise LogError(f"has shape {arr.shape}; expected one value per sample",
                                   column=key)
                columns[key] = arr.astype(float)
            return columns
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise LogError(f"{path} is empty; expected a header row and data rows")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise LogError(f"appears more than once in the header ({dup})", column=dup[0])
    values = np.full((len(rows) - 1, len(header)), np.nan)
    for k, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise LogError(f"has {len(row)} fields; the header has {len(header)}", row=k)
        for j, text in enumerate(row):
            try:
                values[k, j] = float(text)
            except ValueError:
                raise LogError(f"{text!r} is not a number", column=header[j], row=k) from None
    return {h: values[:, j] for j, h in enumerate(header)}


def _joint_indices(columns: dict[str, np.ndarray], group: str) -> list[int]:
    out = []
    for name in columns:
        if name.startswith(group + "_"):
            suffix = name[len(group) + 1:]
            if suffix.isdigit():
                out.append(int(suffix))
    return sorted(out)


def read_log(path: str | Path, n_joints: int) -> JointLog:
    """Read and check the log at ``path`` for a robot with ``n_joints`` joints.

    Raises:
        LogError: for a missing column, a wrong number of joints, a non-increasing or
            irregular time column (with the spacing found), NaN or infinite values, or
            angles beyond +-2 pi (plainly not radians).

    """
    path = Path(path)
    columns = _read_columns(path)
    if "t" not in columns:
        raise LogError(f"missing; the log has {sorted(columns)}", column="t")
    n = len(columns["t"])
    if n < 3:
        raise LogError(f"has {n} samples; expected at least 3", column="t")
    for group in _GROUPS:
        found = _joint_indices(columns, group)
        if not found:
            if group in ("theta", "tau"):
                raise LogError(f"missing; expected {group}_1..{group}_{n_joints}",
                               column=f"{group}_1")
            continue
        expected = list(range(1, n_joints + 1))
        if found != expected:
            extra = sorted(set(found) - set(expected))
            missing = sorted(set(expected) - set(found))
            what = (f"the log has {group}_{extra[0]} but the model has {n_joints} joints"
                    if extra else f"missing while the model has {n_joints} joints")
            raise LogError(what, column=f"{group}_{(extra or missing)[0]}")
    for name, col in columns.items():
        bad = np.flatnonzero(~np.isfinite(col))
        if len(bad):
            raise LogError(f"value {col[bad[0]]} is not finite", column=name, row=int(bad[0]))
    t = columns["t"]
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if len(bad):
        raise LogError(f"time does not increase ({t[bad[0]]} s then {t[bad[0] + 1]} s)",
                       column="t", row=int(bad[0]) + 1)
    median = float(np.median(steps))
    off = np.flatnonzero(np.abs(steps - median) > TIME_SPACING_REL * median)
    if len(off):
        raise LogError(f"irregular time spacing: steps from {steps.min():.9g} to "
                       f"{steps.max():.9g} s around a median of {median:.9g} s (first "
                       f"{steps[off[0]]:.9g} s)", column="t", row=int(off[0]) + 1)

    def group(name: str) -> np.ndarray | None:
        if f"{name}_1" not in columns:
            return None
        return np.column_stack([columns[f"{name}_{i}"] for i in range(1, n_joints + 1)])

    theta = group("theta")
    beyond = np.argwhere(np.abs(theta) > ANGLE_LIMIT_RAD)
    if len(beyond):
        k, j = beyond[0]
        raise LogError(f"angle {theta[k, j]:.6g} is beyond +-2 pi: angles must be in rad "
                       "(degrees?)", column=f"theta_{j + 1}", row=int(k))
    return JointLog(t, theta, group("tau"), group("theta_dot"), group("theta_ddot"),
                    group("zeta_hat"), str(path))


def write_log(path: str | Path, t: np.ndarray, **groups: np.ndarray | None) -> Path:
    """Write a log as CSV (or NPZ by the suffix); ``groups`` are (n, joints) arrays."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = {"t": np.asarray(t, dtype=float)}
    for name, arr in groups.items():
        if arr is None:
            continue
        arr = np.asarray(arr, dtype=float)
        for j in range(arr.shape[1]):
            columns[f"{name}_{j + 1}"] = arr[:, j]
    if path.suffix.lower() == ".npz":
        np.savez_compressed(path, **columns)
        return path
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(columns))
        for row in zip(*columns.values(), strict=True):
            writer.writerow([repr(float(x)) for x in row])
    return path
