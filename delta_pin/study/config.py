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

    [nominal]                 # the baseline every factor departs from (see SWEEPS)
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
the key (``controllers.my_eso.bandwidth``). The tables are checked by their own modules:
:mod:`.trajectory_tables`, :mod:`.factor_tables`, :mod:`.includes`, the robot by
:mod:`delta_pin.robot.robot_file` and the controllers by
:mod:`delta_pin.controllers.registry`.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..controllers import NAMED, ControllerSpec, named_spec
from ..controllers.registry import spec_from_table
from ..exceptions import ConfigError
from ..robot.robot_file import PAPER_ROBOT, RobotSpec, parse_robot
from ..trajectories import Trajectory
from .axes import Factor, Sweep
from .factor_tables import parse_grids, parse_sweeps
from .includes import included_controllers
from .sweeps import SWEEPS, nominal_factors
from .tables import number, table, unknown
from .trajectory_tables import (
    BUILTIN_TRAJECTORIES,
    TRAJECTORY_NAMES,
    check_trajectory,
    parse_trajectory,
)

#: Sweep kinds, what their level means, and the range it may take (from :data:`SWEEPS`).
SWEEP_KINDS: dict[str, tuple[str, float, float]] = {
    k.name: (k.meaning, k.lo, k.hi) for k in SWEEPS.values()}

#: Controllers a study can name without a table, with what each is.
CONTROLLERS: dict[str, str] = {label: c.description for label, c in NAMED.items()}


@dataclass(frozen=True)
class StudySetup:
    """What a run needs besides its task: the robot, the controllers and the paths.

    Plain data and user callables only, so it travels to worker processes and Dask.
    """

    robot: RobotSpec = PAPER_ROBOT
    controllers: tuple[ControllerSpec, ...] = ()
    trajectories: tuple[tuple[str, Trajectory], ...] = tuple(
        BUILTIN_TRAJECTORIES.items())

    def controller(self, label: str) -> ControllerSpec:
        """The spec of ``label`` (a predefined one when the study does not define it)."""
        for spec in self.controllers:
            if spec.label == label:
                return spec
        return named_spec(label)

    def trajectory(self, name: str) -> Trajectory:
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
    nominal: tuple[tuple[str, object], ...]
    sweeps: tuple[Sweep, ...]
    source: str = ""
    raw: dict = field(default_factory=dict, compare=False)
    setup: StudySetup = DEFAULT_SETUP
    overrides: tuple[tuple[str, str], ...] = ()

    def nominal_value(self, key: str) -> object:
        """The ``[nominal]`` value of ``key`` (a factor's task field)."""
        return dict(self.nominal)[key]

    @property
    def noise_variance(self) -> float:
        """The nominal noise variance [rad^2]."""
        return self.nominal_value("noise_variance")

    @property
    def sample_period(self) -> float:
        """The nominal control period [s]."""
        return self.nominal_value("sample_period")

    @property
    def trajectory(self) -> str:
        """The nominal trajectory's name."""
        return self.nominal_value("trajectory")

    @property
    def scheme(self) -> str:
        """The nominal integration scheme."""
        return self.nominal_value("scheme")

    @property
    def trajectory_names(self) -> tuple[str, ...]:
        """Every trajectory the study can use: the built-in ones, then its own."""
        return tuple(name for name, _ in self.setup.trajectories)

    def describe_controller(self, label: str) -> str:
        """What ``label`` is, for the report."""
        spec = self.setup.controller(label)
        if label in NAMED and spec == named_spec(label):
            return NAMED[label].description
        changed = ", ".join(f"{k} = {v}" for k, v in spec.params) or "defaults"
        return f"{spec.kind} ({changed})"


_TOP_KEYS = {"study", "nominal", "sweep", "grid", "robot", "controllers", "trajectories",
             "include"}
_STUDY_KEYS = {"name", "duration", "replicates", "seed", "tolerance_mm", "controllers"}


def parse_nominal(nominal: Mapping, names: tuple[str, ...],
                  robot: RobotSpec = PAPER_ROBOT) -> dict[str, object]:
    """The ``[nominal]`` table as task values: each factor's key, checked by its declaration.

    A key left out takes its declared default (a run setting's default in
    :class:`~delta_pin.simulation.settings.SimulationSettings`); ``torque_limit`` takes the
    robot's declared motor limits when the robot file has them. A setting whose default is
    None (ideal) stays None when left out; ``torque_limit`` may be one value or one per
    joint.
    """
    out: dict[str, object] = {}
    for factor in nominal_factors():
        key = factor.nominal
        where = f"nominal.{key}"
        default = factor.nominal_default
        if key == "torque_limit" and robot.torque_limit is not None:
            default = robot.torque_limit
        value = nominal.get(key, default)
        if factor.choices is not None:
            choices = factor.choices(names)
            if value not in choices:
                raise ConfigError(where, f"{value!r}; expected one of {list(choices)}")
            out[key] = value
        elif value is None and default is None:
            out[key] = None
        elif isinstance(value, list | tuple) and key == "torque_limit":
            if len(value) != 3:
                raise ConfigError(where, f"{value!r}; expected one limit or three [N m]")
            out[key] = tuple(float(number(f"{where}[{i}]", x, factor.lo, factor.hi))
                             for i, x in enumerate(value))
        else:
            number(where, value, factor.lo, factor.hi, integer=factor.integer)
            out[key] = int(value) if factor.integer else float(value)
    return out


def parse_config(data: Mapping, source: str = "", folder: str | Path | None = None,
                 import_code: bool = True) -> StudyConfig:
    """Check a parsed TOML document (or a dictionary built in Python) and return the study.

    ``folder`` is where relative paths (URDF, CSV) and user modules are looked up: the
    study file's folder (the current folder when None and ``source`` is empty). With
    ``import_code`` False no user module is imported, and building a controller of one
    raises :class:`~delta_pin.exceptions.ConfigError`.
    """
    folder = Path(folder) if folder is not None else (
        Path(source).resolve().parent if source else Path.cwd())
    unknown("", data, _TOP_KEYS)
    study = data.get("study")
    if not isinstance(study, Mapping):
        raise ConfigError("study", "missing [study] table")
    unknown("study", study, _STUDY_KEYS)
    nominal = table("nominal", data.get("nominal", {}))
    unknown("nominal", nominal, {k.nominal for k in nominal_factors()})
    robot = parse_robot(data.get("robot"), folder)

    tables = dict(table("controllers", data.get("controllers", {})))
    overrides = []
    for label, (fragment, source) in included_controllers(data.get("include", []),
                                                          folder).items():
        if label in tables:  # a tuned fragment replaces the study's own table, and says so
            overrides.append((label, source))
        tables[label] = fragment
    labels = study.get("controllers")
    if not isinstance(labels, list) or not labels:
        raise ConfigError("study.controllers", "a non-empty list of controller labels")
    for i, c in enumerate(labels):
        if not isinstance(c, str) or (c not in NAMED and c not in tables):
            raise ConfigError(f"study.controllers[{i}]",
                              f"unknown controller {c!r}; expected a [controllers.{c}] table "
                              f"or one of {sorted(NAMED)}")
    if len(set(labels)) != len(labels):
        raise ConfigError("study.controllers", "names a controller twice")
    for label in tables:
        if label not in labels:
            raise ConfigError(f"controllers.{label}", "is defined but not listed in "
                                                      "study.controllers")
    specs = {label: spec_from_table(label, tables[label], folder, import_code) if label in tables
             else named_spec(label) for label in labels}
    labels = tuple(labels)

    custom = table("trajectories", data.get("trajectories", {}))
    trajectories = dict(BUILTIN_TRAJECTORIES)
    for name, entry in custom.items():
        if name in BUILTIN_TRAJECTORIES:
            raise ConfigError(f"trajectories.{name}", "is a built-in trajectory's name")
        trajectories[name] = parse_trajectory(name, entry, folder, robot)
    names = tuple(trajectories)

    duration = float(number("study.duration", study.get("duration", 5.0), 0.05, 600))
    nominal_point = parse_nominal(nominal, names, robot)
    for name in custom:
        check_trajectory(f"trajectories.{name}", trajectories[name], robot,
                         nominal_point["sample_period"], duration)

    sweeps = parse_sweeps(data.get("sweep", []), names, specs, labels, robot)
    sweeps += parse_grids(data.get("grid", []), names, specs, labels, robot)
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
        replicates=int(number("study.replicates", study.get("replicates", 3), 1, 1000,
                              integer=True)),
        seed=int(number("study.seed", study.get("seed", 0), 0, 2**31, integer=True)),
        tolerance_mm=float(number("study.tolerance_mm", study.get("tolerance_mm", 5.0),
                                  1e-6, 1e4)),
        controllers=labels,
        nominal=tuple(nominal_point.items()),
        sweeps=tuple(sweeps),
        source=source,
        raw=dict(data),
        setup=setup,
        overrides=tuple(overrides),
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


__all__ = ["BUILTIN_TRAJECTORIES", "CONTROLLERS", "DEFAULT_SETUP", "SWEEP_KINDS",
           "TRAJECTORY_NAMES", "ConfigError", "Factor", "StudyConfig", "StudySetup", "Sweep",
           "load_config", "parse_config", "parse_nominal"]
