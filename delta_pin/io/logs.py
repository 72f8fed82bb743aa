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
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import LogError

#: Angles beyond this are taken for degrees or counts, not radians [rad].
ANGLE_LIMIT_RAD = 2.0 * math.pi
#: Largest relative deviation of a time step from the median step.
TIME_SPACING_REL = 1e-6
#: Plausible sample spacings of a joint log in seconds: 100 kHz to 20 Hz. A log outside
#: this range is most likely in another unit (ms, us), so it is refused unless the unit is
#: named; read in the wrong unit, rates and rho come out wrong by that factor.
PLAUSIBLE_SPACING_S = (1e-5, 5e-2)
#: The units a log's time column may be in, and their size in seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_GROUPS = ("theta", "tau", "theta_dot", "theta_ddot", "zeta_hat")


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
    #: How the log was made from its source (its time base, a resampling), for the summary.
    notes: tuple[str, ...] = ()
    #: True when the samples were interpolated onto a uniform grid (not as logged).
    resampled: bool = False

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.theta.shape[1]

    @property
    def dt(self) -> float:
        """The (regular) sample period [s]."""
        return float(np.median(np.diff(self.t)))


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise LogError(f"{path} is not a readable NPZ archive ({exc})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise LogError(f"{path} holds a single array, not an NPZ archive of named columns")
    columns: dict[str, np.ndarray] = {}
    with data:
        for key in data.files:
            try:
                arr = np.asarray(data[key])
            except (OSError, ValueError, zipfile.BadZipFile) as exc:
                raise LogError(f"cannot be read ({exc})", column=key) from None
            if arr.ndim != 1:
                raise LogError(f"has shape {arr.shape}; expected one value per sample",
                               column=key)
            if not np.issubdtype(arr.dtype, np.number):
                raise LogError(f"holds {arr.dtype} values; expected numbers", column=key)
            columns[key] = arr.astype(float)
    lengths = {key: len(col) for key, col in columns.items()}
    if len(set(lengths.values())) > 1:
        ref = lengths.get("t", next(iter(lengths.values())))
        odd = next(key for key, n in lengths.items() if n != ref)
        raise LogError(f"has {lengths[odd]} samples while 't' has {ref}; every column needs "
                       "one value per sample", column=odd)
    return columns


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise LogError(f"no such log file {path}")
    if path.suffix.lower() == ".npz":
        return _read_npz(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError as exc:
        raise LogError(f"{path} is not a text CSV file (byte {exc.start} is not UTF-8); "
                       "expected a header row and numeric rows, or an .npz archive") from None
    except csv.Error as exc:
        raise LogError(f"{path} is not a readable CSV file ({exc})") from None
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


def read_log(path: str | Path, n_joints: int, time_unit: str | None = None) -> JointLog:
    """Read and check the log at ``path`` for a robot with ``n_joints`` joints.

    ``time_unit`` names the unit of the ``t`` column (a key of :data:`TIME_UNITS`); the log
    is converted to seconds. Without it, ``t`` must be in seconds, and a sample spacing
    outside :data:`PLAUSIBLE_SPACING_S` is refused as a likely unit error.

    Raises:
        LogError: for a missing column, a wrong number of joints, a non-increasing,
            irregular or implausibly spaced time column (with the spacing found), NaN or
            infinite values, or angles beyond +-2 pi (plainly not radians).

    """
    if time_unit is not None and time_unit not in TIME_UNITS:
        raise LogError(f"time unit {time_unit!r} is unknown; expected one of "
                       f"{sorted(TIME_UNITS)}", column="t")
    path = Path(path)
    return check_columns(_read_columns(path), n_joints, str(path), time_unit)


def time_steps(t: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """The steps of ``t``, their median, and the indices of irregular steps.

    A step is irregular when it is off the median by more than :data:`TIME_SPACING_REL`.
    """
    steps = np.diff(t)
    median = float(np.median(steps))
    return steps, median, np.flatnonzero(np.abs(steps - median) > TIME_SPACING_REL * median)


def check_columns(columns: dict[str, np.ndarray], n_joints: int, source: str,
                  time_unit: str | None = None, notes: tuple[str, ...] = (),
                  resampled: bool = False) -> JointLog:
    """Check named columns (``t``, ``theta_1``..., see the module) and make a JointLog.

    Every reader (CSV, NPZ, ROS 2 bags) ends here, so every format meets the same checks
    with the same messages; see :func:`read_log` for the checks and ``time_unit``.
    """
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
    lo, hi = PLAUSIBLE_SPACING_S
    if time_unit is None and not lo <= median <= hi:
        guess = "ms" if 1e-2 <= median <= 50 else "us" if 10 <= median <= 5e4 else None
        hint = (f"; if t is in {guess}, pass --time-unit {guess}" if guess else
                f"; name its unit with --time-unit ({', '.join(TIME_UNITS)})")
        raise LogError(f"median sample spacing {median:.6g} is outside the plausible range "
                       f"for joint logs in seconds ({lo:g} to {hi:g} s){hint}", column="t")
    if time_unit is not None:
        t = t * TIME_UNITS[time_unit]
    steps, median, off = time_steps(t)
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
                    group("zeta_hat"), source, tuple(notes), resampled)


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
