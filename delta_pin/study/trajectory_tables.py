"""A study's own trajectories: ``[trajectories.<name>]`` tables, checked on the robot.

A table gives minimum-jerk ``waypoints`` [m] with segment ``durations`` [s] (``repeat``
to start over), or a ``csv`` file of t, x, y, z. Each is checked before any run: every
point reachable, no segment shorter than :data:`MIN_SAMPLES_PER_SEGMENT` samples, and no
speed or acceleration a Delta could not have (a unit error, most often).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError, DeltaPinError
from ..robot.robot_file import PAPER_ROBOT, RobotSpec
from ..trajectories import (
    CartesianTrajectory,
    Circle,
    PickAndPlace,
    SampledPath,
    Trajectory,
    Waypoints,
    joint_reference,
    read_mat_path,
)
from .tables import number, table, unknown

#: The built-in trajectories: the paper's circle, a fast circle, pick-and-place.
BUILTIN_TRAJECTORIES: dict[str, CartesianTrajectory] = {
    "circle": Circle(), "fast_circle": Circle(period=0.5, name="fast_circle"),
    "pick_and_place": PickAndPlace()}
TRAJECTORY_NAMES = tuple(BUILTIN_TRAJECTORIES)

#: Fastest platform motion a path may ask for: faster is taken for a unit error.
MAX_PATH_SPEED_M_S = 10.0
MAX_PATH_ACCELERATION_M_S2 = 300.0
#: The fewest control samples a waypoint segment may last.
MIN_SAMPLES_PER_SEGMENT = 10


def _point(where: str, value: object) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ConfigError(where, f"{value!r}; expected [x, y, z] in m")
    return tuple(float(number(f"{where}[{i}]", v, -10.0, 10.0)) for i, v in enumerate(value))


def _read_path_csv(where: str, path: Path) -> SampledPath:
    if not path.is_file():
        raise ConfigError(where, f"no such file {path}")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ConfigError(where, f"{path} is not a text CSV file ({exc})") from None
    if not rows or [h.strip() for h in rows[0]] != ["t", "x", "y", "z"]:
        raise ConfigError(where, f"{path}: the header must be t, x, y, z")
    t, points = [], []
    for k, row in enumerate(rows[1:]):
        try:
            values = [float(x) for x in row]
        except ValueError:
            raise ConfigError(where, f"{path} data row {k}: {row!r} is not four numbers") \
                from None
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ConfigError(where, f"{path} data row {k}: {row!r} is not four finite numbers")
        if t and values[0] <= t[-1]:
            raise ConfigError(where, f"{path} data row {k}: t = {values[0]:g} s does not "
                                     "increase")
        t.append(values[0])
        points.append(tuple(values[1:]))
    if len(t) < 2:
        raise ConfigError(where, f"{path}: at least two data rows")
    return SampledPath(tuple(t), tuple(points), name=path.stem)


def _file(where: str, value: object, folder: Path) -> Path:
    """A table's file path: ``$VAR`` expanded, relative to the study's folder."""
    if not isinstance(value, str):
        raise ConfigError(where, f"{value!r}; expected the path of a file")
    expanded = os.path.expandvars(value)
    if "$" in expanded:
        raise ConfigError(where, f"{value!r} names an unset environment variable")
    return folder / expanded


def parse_trajectory(name: str, entry: object, folder: Path,
                     robot: RobotSpec | None = None) -> Trajectory:
    """The trajectory of a ``[trajectories.<name>]`` table (paths relative to ``folder``).

    ``file`` is a robot's own joint path (a ``.mat`` with ``Qrad`` and ``time``), read in
    the robot's joint convention; ``csv`` a Cartesian path of t, x, y, z; else minimum-jerk
    ``waypoints``. File paths may name environment variables (``$DELTA_PIN_RL5/...``).
    """
    where = f"trajectories.{name}"
    entry = table(where, entry)
    unknown(where, entry, {"waypoints", "durations", "csv", "file", "repeat"})
    if "file" in entry:
        if set(entry) - {"file"}:
            raise ConfigError(where, "a file path takes no other key")
        path = _file(f"{where}.file", entry["file"], folder)
        if not path.is_file():
            raise ConfigError(f"{where}.file", f"no such file {path}")
        try:
            return read_mat_path(path, (robot or PAPER_ROBOT).convention, name)
        except DeltaPinError as exc:
            raise ConfigError(f"{where}.file", str(exc)) from None
    if "csv" in entry:
        if "waypoints" in entry or "durations" in entry:
            raise ConfigError(where, "give either csv or waypoints and durations")
        path = _file(f"{where}.csv", entry["csv"], folder)
        return dataclasses.replace(_read_path_csv(f"{where}.csv", path), name=name)
    points = entry.get("waypoints")
    durations = entry.get("durations")
    if not isinstance(points, list) or len(points) < 2:
        raise ConfigError(f"{where}.waypoints", "a list of at least two [x, y, z] points [m]")
    if not isinstance(durations, list) or len(durations) != len(points) - 1:
        raise ConfigError(f"{where}.durations", f"a list of {len(points) - 1} durations [s], "
                                                "one per segment")
    pts = tuple(_point(f"{where}.waypoints[{k}]", p) for k, p in enumerate(points))
    durs = tuple(float(number(f"{where}.durations[{k}]", d, 1e-6, 1e4))
                 for k, d in enumerate(durations))
    repeat = entry.get("repeat", False)
    if not isinstance(repeat, bool):
        raise ConfigError(f"{where}.repeat", f"{repeat!r} is not true or false")
    if repeat and pts[0] != pts[-1]:
        raise ConfigError(f"{where}.repeat", "needs the last waypoint equal to the first")
    return Waypoints(pts, durs, name=name, repeat=repeat)


def check_trajectory(where: str, traj: Trajectory, robot: RobotSpec,
                     sample_period: float, duration: float) -> None:
    """Refuse a path that leaves the workspace or moves too fast, naming the point."""
    geometry = robot.geometry
    if isinstance(traj, Waypoints):
        for k, p in enumerate(traj.points):
            try:
                geometry.inverse_kinematics(np.array(p))
            except DeltaPinError as exc:
                raise ConfigError(f"{where}.waypoints[{k}]", f"{list(p)} m: {exc}") from None
        for k, d in enumerate(traj.durations):
            if d < MIN_SAMPLES_PER_SEGMENT * sample_period:
                raise ConfigError(f"{where}.durations[{k}]",
                                  f"{d:g} s is too fast for the sample period "
                                  f"{sample_period:g} s (a segment needs at least "
                                  f"{MIN_SAMPLES_PER_SEGMENT} samples)")
    if isinstance(traj, SampledPath):
        for k, p in enumerate(traj.points):
            try:
                geometry.inverse_kinematics(np.array(p))
            except DeltaPinError as exc:
                raise ConfigError(f"{where}.csv", f"data row {k}: {list(p)} m: {exc}") from None
    t = np.arange(int(round(duration / sample_period)) + 1) * sample_period
    if isinstance(traj, CartesianTrajectory):  # its own derivatives, before the kinematics
        _, vel, acc = traj.bind(geometry).evaluate(t)
    else:  # a joint path: the platform's motion through the kinematics
        try:
            ref = joint_reference(traj, geometry, t)
        except DeltaPinError as exc:
            raise ConfigError(where, str(exc)) from None
        vel, acc = ref.p_dot, ref.p_ddot
    speed, accel = np.linalg.norm(vel, axis=1), np.linalg.norm(acc, axis=1)
    for values, limit, what, unit in ((speed, MAX_PATH_SPEED_M_S, "speed", "m/s"),
                                      (accel, MAX_PATH_ACCELERATION_M_S2, "acceleration",
                                       "m/s^2")):
        if values.max() > limit:
            k = int(np.argmax(values > limit))
            raise ConfigError(where, f"asks for a platform {what} of {values.max():.3g} {unit} "
                                     f"(first above {limit:g} at t = {t[k]:g} s): too fast "
                                     "for a Delta; check the units (m, s)")
    try:
        joint_reference(traj, geometry, t)
    except DeltaPinError as exc:
        raise ConfigError(where, str(exc)) from None
