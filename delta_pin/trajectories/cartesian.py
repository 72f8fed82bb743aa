"""Cartesian reference paths: the paper's circle, pick-and-place, waypoints, sampled paths."""

from __future__ import annotations

import dataclasses
import math
from abc import abstractmethod
from dataclasses import dataclass

import numpy as np

from ..exceptions import DeltaPinError, ParameterError, TrajectoryError
from ..robot.kinematics import DeltaGeometry
from .base import JointReference, Trajectory


class CartesianTrajectory(Trajectory):
    """A platform path p(t) with analytic derivatives; all in m, m/s, m/s^2.

    Its joint reference follows through the kinematics, not by finite differences of IK:
    theta_d = IK(p), theta_dot_d = J^-1 p_dot, theta_ddot_d = J^-1 (p_ddot - J_dot
    theta_dot_d). Add a path by subclassing it and writing :meth:`evaluate`.
    """

    @abstractmethod
    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at times ``t`` (n,), each (n, 3)."""

    def reference(self, geometry: DeltaGeometry, t: np.ndarray) -> JointReference:
        pos, vel, acc = self.bind(geometry).evaluate(t)
        n = len(t)
        theta = np.empty((n, 3))
        theta_dot = np.empty((n, 3))
        theta_ddot = np.empty((n, 3))
        for k in range(n):
            try:
                th = geometry.inverse_kinematics(pos[k])
                jac = geometry.jacobian(th, pos[k])
                td = np.linalg.solve(jac, vel[k])
                drift = geometry.jacobian_drift(th, td, pos[k])
            except DeltaPinError as exc:
                raise TrajectoryError(float(t[k]), f"p = {pos[k]} m: {exc}") from exc
            theta[k], theta_dot[k] = th, td
            theta_ddot[k] = np.linalg.solve(jac, acc[k] - drift)
        return JointReference(np.asarray(t, dtype=float), pos, vel, acc, theta, theta_dot,
                              theta_ddot)


@dataclass(frozen=True)
class Circle(CartesianTrajectory):
    """Horizontal circle p = c + r (cos w t, sin w t, 0), w = 2 pi / period.

    The default is the reading of the paper's unstated reference (docs/reading-the-paper.md):
    radius 50 mm about the z axis at the theta = 0 height, period 2 s, from (r, 0) at t = 0.

    Attributes:
        radius: r [m].
        period: [s].
        centre: c [m]; None puts it on the z axis at the theta = 0 platform height.

    """

    radius: float = 0.05
    period: float = 2.0
    centre: tuple[float, float, float] | None = None
    name: str = "circle"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ParameterError("radius", self.radius, "a positive radius in m")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ParameterError("period", self.period, "a positive period in s")

    def bind(self, geometry: DeltaGeometry) -> Circle:
        if self.centre is not None:
            return self
        z0 = float(geometry.forward_kinematics(np.zeros(3))[2])
        return dataclasses.replace(self, centre=(0.0, 0.0, z0))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.centre is None:
            raise ParameterError("centre", None, "a centre; call bind(geometry) first")
        w = 2 * math.pi / self.period
        t = np.asarray(t, dtype=float)
        c, s = np.cos(w * t), np.sin(w * t)
        z = np.zeros_like(t)
        r = self.radius
        pos = np.column_stack([r * c, r * s, z]) + np.array(self.centre)
        vel = np.column_stack([-r * w * s, r * w * c, z])
        acc = np.column_stack([-r * w * w * c, -r * w * w * s, z])
        return pos, vel, acc

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "radius_m": self.radius, "period_s": self.period,
                "centre_m": None if self.centre is None else list(self.centre)}


@dataclass(frozen=True)
class PickAndPlace(CartesianTrajectory):
    """The industrial pick-and-place cycle: up, across, down, and back, repeated.

    Each of the six straight segments (``lift`` up, ``span`` across along x, ``lift``
    down, then the same back) follows a minimum-jerk (quintic) time law, so position,
    velocity and acceleration are continuous and vanish at the corners. The cycle time is
    split between the vertical and horizontal segments in proportion to the square roots
    of their lengths (equal peak accelerations for the quintic law).

    Attributes:
        span: horizontal travel [m] (305 mm: the "Adept cycle").
        lift: vertical travel [m] (25 mm).
        cycle: duration of one full cycle there and back [s].
        height: z of the lower points [m]; None puts them 40 mm below the theta = 0 height.

    """

    span: float = 0.305
    lift: float = 0.025
    cycle: float = 0.5
    height: float | None = None
    name: str = "pick_and_place"

    def __post_init__(self) -> None:
        for field_name in ("span", "lift", "cycle"):
            value = getattr(self, field_name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(field_name, value, "a positive finite number")

    def bind(self, geometry: DeltaGeometry) -> PickAndPlace:
        if self.height is not None:
            return self
        z0 = float(geometry.forward_kinematics(np.zeros(3))[2])
        return dataclasses.replace(self, height=z0 - 0.04)

    def _segments(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        h = self.span / 2
        lo, hi = self.height, self.height + self.lift
        points = [(-h, lo), (-h, hi), (h, hi), (h, lo), (h, hi), (-h, hi), (-h, lo)]
        wv, wh = math.sqrt(self.lift), math.sqrt(self.span)
        unit = self.cycle / (4 * wv + 2 * wh)
        out = []
        for (x0, z0), (x1, z1) in zip(points[:-1], points[1:], strict=True):
            dur = unit * (wh if z0 == z1 else wv)
            out.append((dur, np.array([x0, 0.0, z0]), np.array([x1, 0.0, z1])))
        return out

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.height is None:
            raise ParameterError("height", None, "a height; call bind(geometry) first")
        return minimum_jerk(np.mod(np.asarray(t, dtype=float), self.cycle), self._segments())

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "span_m": self.span, "lift_m": self.lift,
                "cycle_s": self.cycle, "height_m": self.height}


def minimum_jerk(t: np.ndarray, segments: list[tuple[float, np.ndarray, np.ndarray]]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Straight segments (duration [s], start, end [m]) in a row, each on the quintic law.

    p = a + (b - a)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t0) / duration, so velocity and
    acceleration vanish at every corner (Flash and Hogan's minimum-jerk path). After the
    last segment the platform rests at its end.
    """
    t = np.asarray(t, dtype=float)
    pos, vel, acc = (np.zeros((len(t), 3)) for _ in range(3))
    start = 0.0
    for k, (dur, a, b) in enumerate(segments):
        last = k == len(segments) - 1
        mask = (t >= start) & ((t <= start + dur) if last else (t < start + dur))
        s = (t[mask] - start) / dur
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum-jerk law
        d_shape = (30 * s**2 - 60 * s**3 + 30 * s**4) / dur
        dd_shape = (60 * s - 180 * s**2 + 120 * s**3) / dur**2
        pos[mask] = a + np.outer(shape, b - a)
        vel[mask] = np.outer(d_shape, b - a)
        acc[mask] = np.outer(dd_shape, b - a)
        start += dur
    if segments:
        pos[t > start] = segments[-1][2]
    return pos, vel, acc


@dataclass(frozen=True)
class Waypoints(CartesianTrajectory):
    """Minimum-jerk straight segments through Cartesian waypoints; a repeated point dwells.

    Attributes:
        points: the waypoints [m], the first where the path starts.
        durations: one duration per segment [s] (``len(points) - 1`` of them); a segment
            between two equal points is a dwell.
        name: the trajectory's name in records.
        repeat: start over after the last segment (the last point must be the first);
            otherwise the platform rests at the last point.

    """

    points: tuple[tuple[float, float, float], ...]
    durations: tuple[float, ...]
    name: str = "waypoints"
    repeat: bool = False

    def __post_init__(self) -> None:
        if len(self.points) < 2:
            raise ParameterError("waypoints", len(self.points), "at least two points")
        for k, p in enumerate(self.points):
            if len(p) != 3 or not all(math.isfinite(float(x)) for x in p):
                raise ParameterError(f"waypoints[{k}]", p, "three finite coordinates in m")
        if len(self.durations) != len(self.points) - 1:
            raise ParameterError("durations", len(self.durations),
                                 f"{len(self.points) - 1} durations, one per segment")
        for k, d in enumerate(self.durations):
            if not (math.isfinite(d) and d > 0):
                raise ParameterError(f"durations[{k}]", d, "a positive duration in s")
        if self.repeat and tuple(self.points[0]) != tuple(self.points[-1]):
            raise ParameterError("repeat", self.repeat, "a last waypoint equal to the first")

    def segments(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """(duration, start, end) of each segment."""
        pts = [np.asarray(p, dtype=float) for p in self.points]
        return [(d, a, b) for d, a, b in zip(self.durations, pts[:-1], pts[1:], strict=True)]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        if self.repeat:
            t = np.mod(t, sum(self.durations))
        return minimum_jerk(t, self.segments())

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "waypoints_m": [list(p) for p in self.points],
                "durations_s": list(self.durations), "repeat": self.repeat}


@dataclass(frozen=True)
class SampledPath(CartesianTrajectory):
    """A path given as samples (t, x, y, z), interpolated by a C2 cubic spline.

    The spline (scipy's ``CubicSpline``, clamped: zero velocity at both ends) gives
    position, velocity and acceleration analytically. Before the first sample the platform
    rests at the first point, after the last at the last one.

    Attributes:
        t: sample times [s], increasing, from 0.
        points: (x, y, z) per sample [m].
        name: the trajectory's name in records.

    """

    t: tuple[float, ...]
    points: tuple[tuple[float, float, float], ...]
    name: str = "sampled"

    def __post_init__(self) -> None:
        if len(self.t) < 2 or len(self.t) != len(self.points):
            raise ParameterError("rows", len(self.t), "at least two rows of t, x, y, z")
        steps = np.diff(self.t)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise ParameterError(f"row {k} t", self.t[k], "times that increase")

    def _spline(self):
        from scipy.interpolate import CubicSpline

        return CubicSpline(np.asarray(self.t), np.asarray(self.points), bc_type="clamped")

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        spline = self._spline()
        tc = np.clip(np.asarray(t, dtype=float), self.t[0], self.t[-1])
        pos, vel, acc = spline(tc), spline(tc, 1), spline(tc, 2)
        outside = (np.asarray(t) < self.t[0]) | (np.asarray(t) > self.t[-1])
        vel[outside] = 0.0
        acc[outside] = 0.0
        return pos, vel, acc

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "rows": len(self.t), "duration_s": self.t[-1]}


