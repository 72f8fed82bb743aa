"""A comparison study as a TOML file (or a dictionary built in Python), checked on load.

Example::

    include = ["tuned/*.toml"]   # optional: [controllers.*] fragments (from delta-pin tune)

    [study]
    name = "mine"
    duration = 2.0            # s, per run
    replicates = 3            # Monte Carlo draws per cell (noise seed, mismatch jitter)
    seed = 0
    tolerance_mm = 5.0        # "within tolerance": last-second platform error RMS
    controllers = ["pd_only", "virtual_sensor", "my_eso"]   # labels that run

    [robot]                   # optional: the paper's robot by default
    parameters = { lower_arm_length = 0.5, platform_mass = 0.3 }   # DeltaParameters, SI
    friction = { gamma4 = [0.3, 0.3, 0.3] }                         # FrictionParameters
    # or: urdf = "my_delta.urdf"  (a Delta with <loop_joint> closures; relative paths)

    [controllers.my_eso]      # a built-in kind with its parameters (see KINDS) ...
    type = "linear_eso"
    bandwidth = 300.0
    # ... or type = "package.module:factory", the remaining keys its keyword arguments

    [nominal]                 # the baseline every factor departs from
    noise_variance = 1e-3
    sample_period = 1e-3
    trajectory = "circle"     # circle, fast_circle, pick_and_place or a [trajectories] name
    scheme = "multirate"

    [trajectories.square]     # minimum-jerk segments between waypoints [m], durations [s]
    waypoints = [[0.0, 0.0, -0.38], [0.05, 0.0, -0.38], [0.05, 0.05, -0.38]]
    durations = [0.5, 0.5]
    repeat = false            # true: start over (the last waypoint must be the first)
    # or: csv = "path.csv" with columns t, x, y, z

    [[sweep]]                 # one factor at a time (see SWEEPS)
    kind = "payload"
    levels = [0.0, 0.5]

    [[sweep]]                 # a gain axis
    kind = "gain"
    controller = "my_eso"
    parameter = "bandwidth"
    levels = [100.0, 300.0, 1000.0]

    [[grid]]                  # crossed factors: a full factorial
    payload = [0.0, 0.5]
    noise = [0.0, 1e-3]
    gain = { controller = "virtual_sensor", parameter = "lambda2", levels = [2000, 5000] }

Unknown keys, values out of range and unknown names are errors that name the file and
the key (``controllers.my_eso.bandwidth``).
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import ConfigError, DeltaPinError
from ..simulation.simulator import SCHEMES
from ..trajectories import CartesianTrajectory, Circle, PickAndPlace, SampledPath, Waypoints
from .kinds import (
    KINDS,
    PREDEFINED,
    ControllerSpec,
    declared_parameter,
    predefined_spec,
    spec_from_table,
)
from .robot import PAPER_ROBOT, RobotSpec, parse_robot
from .sweeps import SWEEPS

#: Sweep kinds, what their level means, and the range it may take (from :data:`SWEEPS`).
SWEEP_KINDS: dict[str, tuple[str, float, float]] = {
    k.name: (k.meaning, k.lo, k.hi) for k in SWEEPS.values()}

#: The built-in trajectories: the paper's circle, a fast circle, pick-and-place.
BUILTIN_TRAJECTORIES: dict[str, CartesianTrajectory] = {
    "circle": Circle(), "fast_circle": Circle(period=0.5, name="fast_circle"),
    "pick_and_place": PickAndPlace()}
TRAJECTORY_NAMES = tuple(BUILTIN_TRAJECTORIES)

#: Controllers a study can name without a table, with what each is.
CONTROLLERS: dict[str, str] = {label: text for label, (_, _, text) in PREDEFINED.items()}

#: Fastest platform motion a path may ask for: faster is taken for a unit error.
MAX_PATH_SPEED_M_S = 10.0
MAX_PATH_ACCELERATION_M_S2 = 300.0
#: The fewest control samples a waypoint segment may last.
MIN_SAMPLES_PER_SEGMENT = 10

# A factor of a cell: (sweep kind, level, target "label.parameter" of a gain axis or "").
Factor = tuple[str, float, str]


@dataclass(frozen=True)
class Sweep:
    """One axis of the study: its name in run ids and its cells.

    Attributes:
        kind: the axis name (a sweep kind, ``gain-<label>-<parameter>`` or ``grid<i>``).
        levels: one number per cell: the level of a one-factor sweep, else the cell's index.
        jitter: the relative jitter of the mismatch draws (mass and inertia) [-].
        cells: per cell the factors it sets; empty for a one-factor sweep of ``kind``.
        labels: per cell its label in reports (empty: the level).
        meaning: the axis label in reports.

    """

    kind: str
    levels: tuple[float, ...]
    jitter: float = 0.05
    cells: tuple[tuple[Factor, ...], ...] = ()
    labels: tuple[str, ...] = ()
    meaning: str = ""

    def factors(self, index: int) -> tuple[Factor, ...]:
        """The factors of cell ``index``."""
        if self.cells:
            return self.cells[index]
        return ((self.kind, self.levels[index], ""),)

    def label(self, index: int) -> str:
        """Cell ``index`` in a report."""
        return self.labels[index] if self.labels else f"{self.levels[index]:g}"

    @property
    def is_grid(self) -> bool:
        """True for a ``[[grid]]`` of crossed factors."""
        return bool(self.cells) and bool(self.labels)

    @property
    def axis_label(self) -> str:
        """What the axis means (with units)."""
        return self.meaning or SWEEPS[self.kind].meaning


@dataclass(frozen=True)
class StudySetup:
    """What a run needs besides its task: the robot, the controllers and the paths.

    Plain data and user callables only, so it travels to worker processes and Dask.
    """

    robot: RobotSpec = PAPER_ROBOT
    controllers: tuple[ControllerSpec, ...] = ()
    trajectories: tuple[tuple[str, CartesianTrajectory], ...] = tuple(
        BUILTIN_TRAJECTORIES.items())

    def controller(self, label: str) -> ControllerSpec:
        """The spec of ``label`` (a predefined one when the study does not define it)."""
        for spec in self.controllers:
            if spec.label == label:
                return spec
        return predefined_spec(label)

    def trajectory(self, name: str) -> CartesianTrajectory:
        """The trajectory called ``name``."""
        return dict(self.trajectories)[name]


DEFAULT_SETUP = StudySetup()


@dataclass(frozen=True)
class StudyConfig:
    """A checked study (see the module docstring for the file format)."""

    name: str
    duration: float
    replicates: int
    seed: int
    tolerance_mm: float
    controllers: tuple[str, ...]
    noise_variance: float
    sample_period: float
    trajectory: str
    sweeps: tuple[Sweep, ...]
    scheme: str = "multirate"
    source: str = ""
    raw: dict = field(default_factory=dict, compare=False)
    setup: StudySetup = DEFAULT_SETUP

    @property
    def trajectory_names(self) -> tuple[str, ...]:
        """Every trajectory the study can use: the built-in ones, then its own."""
        return tuple(name for name, _ in self.setup.trajectories)

    def describe_controller(self, label: str) -> str:
        """What ``label`` is, for the report."""
        spec = self.setup.controller(label)
        if label in PREDEFINED and spec == predefined_spec(label):
            return CONTROLLERS[label]
        changed = ", ".join(f"{k} = {v}" for k, v in spec.params) or "defaults"
        return f"{spec.kind} ({changed})"


_TOP_KEYS = {"study", "nominal", "sweep", "grid", "robot", "controllers", "trajectories",
             "include"}
_STUDY_KEYS = {"name", "duration", "replicates", "seed", "tolerance_mm", "controllers"}
_NOMINAL_KEYS = {"noise_variance", "sample_period", "trajectory", "scheme"}
_SWEEP_KEYS = {"kind", "levels", "jitter", "controller", "parameter"}


def _number(where: str, value: object, lo: float, hi: float, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, f"{value!r} is not a number")
    if integer and not isinstance(value, int):
        raise ConfigError(where, f"{value!r} is not an integer")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(where, f"{value!r} is outside [{lo:g}, {hi:g}]")
    return value


def _unknown(where: str, table: Mapping, allowed: set[str]) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise ConfigError(f"{where}.{extra[0]}" if where else extra[0],
                          f"unknown key; expected one of {sorted(allowed)}")


def _table(where: str, value: object) -> Mapping:
    if not isinstance(value, Mapping):
        raise ConfigError(where, "must be a table")
    return value


# --- trajectories ------------------------------------------------------------------------


def _point(where: str, value: object) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ConfigError(where, f"{value!r}; expected [x, y, z] in m")
    return tuple(float(_number(f"{where}[{i}]", v, -10.0, 10.0)) for i, v in enumerate(value))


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


def _parse_trajectory(name: str, table: object, folder: Path) -> CartesianTrajectory:
    where = f"trajectories.{name}"
    table = _table(where, table)
    _unknown(where, table, {"waypoints", "durations", "csv", "repeat"})
    if "csv" in table:
        if "waypoints" in table or "durations" in table:
            raise ConfigError(where, "give either csv or waypoints and durations")
        path = table["csv"]
        if not isinstance(path, str):
            raise ConfigError(f"{where}.csv", f"{path!r}; expected the path of a CSV file")
        return dataclasses.replace(_read_path_csv(f"{where}.csv", folder / path), name=name)
    points = table.get("waypoints")
    durations = table.get("durations")
    if not isinstance(points, list) or len(points) < 2:
        raise ConfigError(f"{where}.waypoints", "a list of at least two [x, y, z] points [m]")
    if not isinstance(durations, list) or len(durations) != len(points) - 1:
        raise ConfigError(f"{where}.durations", f"a list of {len(points) - 1} durations [s], "
                                                "one per segment")
    pts = tuple(_point(f"{where}.waypoints[{k}]", p) for k, p in enumerate(points))
    durs = tuple(float(_number(f"{where}.durations[{k}]", d, 1e-6, 1e4))
                 for k, d in enumerate(durations))
    repeat = table.get("repeat", False)
    if not isinstance(repeat, bool):
        raise ConfigError(f"{where}.repeat", f"{repeat!r} is not true or false")
    if repeat and pts[0] != pts[-1]:
        raise ConfigError(f"{where}.repeat", "needs the last waypoint equal to the first")
    return Waypoints(pts, durs, name=name, repeat=repeat)


def _check_trajectory(where: str, traj: CartesianTrajectory, robot: RobotSpec,
                      sample_period: float, duration: float) -> None:
    """Refuse a path that leaves the workspace or moves too fast, naming the point."""
    import numpy as np

    from ..trajectories import joint_reference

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
    _, vel, acc = traj.bind(geometry).evaluate(t)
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


# --- factors -----------------------------------------------------------------------------


def _levels(where: str, kind: str, values: object, names: tuple[str, ...],
            gain_field: dataclasses.Field | None = None) -> tuple[float, ...]:
    if not isinstance(values, list) or not values:
        raise ConfigError(where, "a non-empty list of levels")
    sweep = SWEEPS[kind]
    out = []
    for j, x in enumerate(values):
        at = f"{where}[{j}]"
        if kind == "trajectory" and isinstance(x, str):
            if x not in names:
                raise ConfigError(at, f"unknown trajectory {x!r}; expected one of {list(names)}")
            x = names.index(x)
        elif kind == "trajectory":
            _number(at, x, 0, len(names) - 1, integer=True)
        elif gain_field is not None:
            lo, hi = gain_field.metadata["valid"]
            unit = gain_field.metadata["unit"]
            if isinstance(x, bool) or not isinstance(x, int | float) or not (
                    math.isfinite(x) and lo <= x <= hi):
                raise ConfigError(at, f"{x!r} is outside [{lo:g}, {hi:g}] {unit} for "
                                      f"{gain_field.name}")
        else:
            _number(at, x, sweep.lo, sweep.hi, integer=sweep.integer)
        out.append(float(x))
    return tuple(out)


def _gain_target(where: str, table: Mapping, specs: Mapping[str, ControllerSpec],
                 labels: tuple[str, ...]) -> tuple[str, dataclasses.Field]:
    label = table.get("controller")
    if label not in labels:
        raise ConfigError(f"{where}.controller", f"{label!r}; expected one of the study's "
                                                 f"controllers {list(labels)}")
    spec = specs[label]
    declaration = spec.declaration
    parameter = table.get("parameter")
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


def _parse_sweeps(raw: object, names: tuple[str, ...], specs: Mapping[str, ControllerSpec],
                  labels: tuple[str, ...], robot: RobotSpec) -> list[Sweep]:
    if not isinstance(raw, list):
        raise ConfigError("sweep", "a list of [[sweep]] tables")
    sweeps = []
    for i, sw in enumerate(raw):
        where = f"sweep[{i}]"
        sw = _table(where, sw)
        _unknown(where, sw, _SWEEP_KEYS)
        kind = sw.get("kind")
        if kind not in SWEEPS:
            raise ConfigError(f"{where}.kind", f"unknown sweep {kind!r}; expected one of "
                                               f"{sorted(SWEEPS)}")
        _check_robot_for(f"{where}.kind", kind, robot)
        jitter = float(_number(f"{where}.jitter", sw.get("jitter", 0.05), 0.0, 0.5))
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
        labels_ = tuple(names[int(v)] for v in levels) if kind == "trajectory" else ()
        sweeps.append(Sweep(kind, levels, jitter, labels=labels_))
    return sweeps


def _parse_grids(raw: object, names: tuple[str, ...], specs: Mapping[str, ControllerSpec],
                 labels: tuple[str, ...], robot: RobotSpec) -> list[Sweep]:
    if not isinstance(raw, list):
        raise ConfigError("grid", "a list of [[grid]] tables")
    grids = []
    for i, table in enumerate(raw):
        where = f"grid[{i}]"
        table = _table(where, table)
        _unknown(where, table, set(SWEEPS) | {"jitter"})
        axes: list[list[Factor]] = []
        for key, value in table.items():
            if key == "jitter":
                continue
            _check_robot_for(f"{where}.{key}", key, robot)
            if key == "gain":
                for j, g in enumerate(value if isinstance(value, list) else [value]):
                    at = f"{where}.gain" + (f"[{j}]" if isinstance(value, list) else "")
                    g = _table(at, g)
                    _unknown(at, g, {"controller", "parameter", "levels"})
                    label, f = _gain_target(at, g, specs, labels)
                    levels = _levels(f"{at}.levels", "gain", g.get("levels"), names, f)
                    axes.append([("gain", lv, f"{label}.{f.name}") for lv in levels])
            else:
                levels = _levels(f"{where}.{key}", key, value, names)
                axes.append([(key, lv, "") for lv in levels])
        if not axes:
            raise ConfigError(where, f"no factors; give sweep kinds as keys ({sorted(SWEEPS)})")
        cells = tuple(itertools.product(*axes))
        jitter = float(_number(f"{where}.jitter", table.get("jitter", 0.05), 0.0, 0.5))

        def text(factor: Factor) -> str:
            kind, level, target = factor
            if kind == "trajectory":
                return f"trajectory={names[int(level)]}"
            return f"{target or kind}={level:g}"

        grids.append(Sweep(f"grid{i}", tuple(float(k) for k in range(len(cells))), jitter,
                           cells, tuple(", ".join(text(f) for f in cell) for cell in cells),
                           "cell: " + " × ".join(
                               (target or kind) for kind, _, target in (a[0] for a in axes))))
    return grids


def _included_controllers(patterns: object, folder: Path) -> dict[str, Mapping]:
    """The ``[controllers.*]`` tables of the files ``include`` names (globs, in order)."""
    if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
        raise ConfigError("include", f"{patterns!r}; expected a list of file patterns")
    out: dict[str, Mapping] = {}
    for i, pattern in enumerate(patterns):
        paths = sorted(folder.glob(pattern))
        if not paths:
            raise ConfigError(f"include[{i}]", f"{pattern!r} matches no file in {folder}")
        for path in paths:
            try:
                fragment = tomllib.loads(path.read_text(encoding="utf-8"))
            except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
                raise ConfigError(f"include[{i}]", f"{path} is not valid TOML ({exc})") from None
            _unknown(f"include[{i}] ({path.name})", fragment, {"controllers"})
            out.update(_table(f"{path.name}: controllers", fragment.get("controllers", {})))
    return out


# --- the whole study ---------------------------------------------------------------------


def parse_config(data: Mapping, source: str = "", folder: str | Path | None = None
                 ) -> StudyConfig:
    """Check a parsed TOML document (or a dictionary built in Python) and return the study.

    ``folder`` is where relative paths (URDF, CSV) and user modules are looked up: the
    study file's folder (the current folder when None and ``source`` is empty).
    """
    folder = Path(folder) if folder is not None else (
        Path(source).resolve().parent if source else Path.cwd())
    _unknown("", data, _TOP_KEYS)
    study = data.get("study")
    if not isinstance(study, Mapping):
        raise ConfigError("study", "missing [study] table")
    _unknown("study", study, _STUDY_KEYS)
    nominal = _table("nominal", data.get("nominal", {}))
    _unknown("nominal", nominal, _NOMINAL_KEYS)
    robot = parse_robot(data.get("robot"), folder)

    tables = dict(_table("controllers", data.get("controllers", {})))
    for label, table in _included_controllers(data.get("include", []), folder).items():
        tables[label] = table  # a tuned fragment replaces the study's own table
    labels = study.get("controllers")
    if not isinstance(labels, list) or not labels:
        raise ConfigError("study.controllers", "a non-empty list of controller labels")
    for i, c in enumerate(labels):
        if not isinstance(c, str) or (c not in PREDEFINED and c not in tables):
            raise ConfigError(f"study.controllers[{i}]",
                              f"unknown controller {c!r}; expected a [controllers.{c}] table "
                              f"or one of {sorted(PREDEFINED)}")
    if len(set(labels)) != len(labels):
        raise ConfigError("study.controllers", "names a controller twice")
    for label in tables:
        if label not in labels:
            raise ConfigError(f"controllers.{label}", "is defined but not listed in "
                                                      "study.controllers")
    specs = {label: spec_from_table(label, tables[label], folder) if label in tables
             else predefined_spec(label) for label in labels}
    labels = tuple(labels)

    custom = _table("trajectories", data.get("trajectories", {}))
    trajectories = dict(BUILTIN_TRAJECTORIES)
    for name, table in custom.items():
        if name in BUILTIN_TRAJECTORIES:
            raise ConfigError(f"trajectories.{name}", "is a built-in trajectory's name")
        trajectories[name] = _parse_trajectory(name, table, folder)
    names = tuple(trajectories)

    duration = float(_number("study.duration", study.get("duration", 5.0), 0.05, 600))
    sample_period = float(_number("nominal.sample_period", nominal.get("sample_period", 1e-3),
                                  1e-4, 2e-2))
    for name in custom:
        _check_trajectory(f"trajectories.{name}", trajectories[name], robot, sample_period,
                          duration)
    trajectory = nominal.get("trajectory", "circle")
    if trajectory not in names:
        raise ConfigError("nominal.trajectory", f"{trajectory!r}; expected one of {list(names)}")
    scheme = nominal.get("scheme", "multirate")
    if scheme not in SCHEMES:
        raise ConfigError("nominal.scheme", f"{scheme!r}; expected one of {SCHEMES}")

    sweeps = _parse_sweeps(data.get("sweep", []), names, specs, labels, robot)
    sweeps += _parse_grids(data.get("grid", []), names, specs, labels, robot)
    if not sweeps:
        raise ConfigError("sweep", "at least one [[sweep]] or [[grid]] table")
    seen: set[str] = set()
    for s in sweeps:
        if s.kind in seen:
            raise ConfigError("sweep", f"two sweeps of kind {s.kind!r}: their runs would share "
                                       "ids; put the levels in one sweep")
        seen.add(s.kind)
    setup = StudySetup(robot, tuple(specs.values()), tuple(trajectories.items()))
    return StudyConfig(
        name=str(study.get("name", Path(source).stem or "study")),
        duration=duration,
        replicates=int(_number("study.replicates", study.get("replicates", 3), 1, 1000,
                               integer=True)),
        seed=int(_number("study.seed", study.get("seed", 0), 0, 2**31, integer=True)),
        tolerance_mm=float(_number("study.tolerance_mm", study.get("tolerance_mm", 5.0),
                                   1e-6, 1e4)),
        controllers=labels,
        noise_variance=float(_number("nominal.noise_variance",
                                     nominal.get("noise_variance", 1e-3), 0, 1e-2)),
        sample_period=sample_period,
        trajectory=trajectory,
        sweeps=tuple(sweeps),
        scheme=scheme,
        source=source,
        raw=dict(data),
        setup=setup,
    )


def load_config(path: str | Path) -> StudyConfig:
    """Read and check a study file.

    Raises:
        ConfigError: naming the file and the key at fault.

    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(str(path), "no such study file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), f"is not a text file (byte {exc.start} is not UTF-8); "
                                     "expected a TOML study file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), f"is not valid TOML ({exc})") from None
    try:
        return parse_config(data, str(path))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc.key}", str(exc).split(": ", 1)[-1]) from None


__all__ = ["BUILTIN_TRAJECTORIES", "CONTROLLERS", "DEFAULT_SETUP", "KINDS", "SWEEP_KINDS",
           "TRAJECTORY_NAMES", "ConfigError", "StudyConfig", "StudySetup", "Sweep",
           "load_config", "parse_config"]
