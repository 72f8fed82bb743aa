"""A comparison study as a TOML file, checked against its schema on load.

Example (``studies/quick.toml``)::

    [study]
    name = "quick"
    duration = 2.0            # s, per run
    replicates = 2            # Monte Carlo draws per grid cell (noise seed, mismatch)
    seed = 0
    tolerance_mm = 5.0        # "within tolerance": last-second platform error RMS
    controllers = ["pd_only", "computed_torque_exact", "virtual_sensor", "linear_eso"]

    [nominal]                 # the baseline every sweep departs from
    noise_variance = 1e-3
    sample_period = 1e-3
    trajectory = "circle"
    scheme = "multirate"      # the plant's integration scheme: multirate or rk4

    [[sweep]]
    kind = "payload"          # see SWEEP_KINDS
    levels = [0.0, 0.5, 1.0]

Unknown keys, values out of range and unknown controller or sweep names are errors that
name the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import ConfigError
from ..simulation.simulator import SCHEMES

#: Sweep kinds, what their level means, and the range it may take.
SWEEP_KINDS: dict[str, tuple[str, float, float]] = {
    "payload": ("mass added to the plant's platform, unknown to the controllers [kg]", 0, 5),
    "mass": ("relative error of the controller's link and platform masses [-]", -0.9, 3),
    "friction": ("factor on the plant's Table I friction [-]", 0, 10),
    "inertia": ("relative error of the known inertia I the estimators use [-]", -0.9, 3),
    "noise": ("variance of the angle noise [rad^2]", 0, 1e-2),
    "sample_period": ("control period [s]", 1e-4, 2e-2),
    "trajectory": ("index into TRAJECTORY_NAMES", 0, 2),
}

#: The trajectories a study can name: the paper's circle, a fast circle, pick-and-place.
TRAJECTORY_NAMES = ("circle", "fast_circle", "pick_and_place")

#: Controllers a study can name, with what each is.
CONTROLLERS: dict[str, str] = {
    "pd_only": "PD alone (Eq. (19))",
    "computed_torque_exact": "computed torque with the plant's exact model and friction",
    "computed_torque_model": "computed torque with the controller's (mismatched) model "
                             "and Table I friction",
    "computed_torque_lumped": "computed torque with the paper's lumped model of the "
                              "controller's parameters and Table I friction",
    "computed_torque_no_friction": "computed torque with the controller's model, friction "
                                   "unmodelled",
    "virtual_sensor": "the paper's virtual sensor: z2 as printed, adaptive gain",
    "virtual_sensor_standard": "virtual sensor with the standard z2, adaptive gain",
    "virtual_sensor_k1": "virtual sensor as printed, k = 1",
    "virtual_sensor_standard_k1": "virtual sensor, standard z2, k = 1",
    "sto_filtered": "PD + standard super-twisting observer, low-pass equivalent injection",
    "levant_third_order": "PD + third-order sliding-mode observer (Levant differentiator)",
    "linear_eso": "PD + linear extended-state observer (ADRC, Gao)",
    "time_delay": "PD + time-delay estimation (Hsia; Youcef-Toumi and Ito)",
}


@dataclass(frozen=True)
class Sweep:
    """One axis of the grid: a kind and its levels."""

    kind: str
    levels: tuple[float, ...]
    jitter: float = 0.05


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


_STUDY_KEYS = {"name", "duration", "replicates", "seed", "tolerance_mm", "controllers"}
_NOMINAL_KEYS = {"noise_variance", "sample_period", "trajectory", "scheme"}
_SWEEP_KEYS = {"kind", "levels", "jitter"}


def _number(where: str, value: object, lo: float, hi: float, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, f"{value!r} is not a number")
    if integer and not isinstance(value, int):
        raise ConfigError(where, f"{value!r} is not an integer")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(where, f"{value!r} is outside [{lo:g}, {hi:g}]")
    return value


def _unknown(where: str, table: dict, allowed: set[str]) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise ConfigError(f"{where}.{extra[0]}" if where else extra[0],
                          f"unknown key; expected one of {sorted(allowed)}")


def parse_config(data: dict, source: str = "") -> StudyConfig:
    """Check a parsed TOML document and return the study it describes."""
    _unknown("", data, {"study", "nominal", "sweep"})
    study = data.get("study")
    if not isinstance(study, dict):
        raise ConfigError("study", "missing [study] table")
    _unknown("study", study, _STUDY_KEYS)
    nominal = data.get("nominal", {})
    if not isinstance(nominal, dict):
        raise ConfigError("nominal", "must be a table")
    _unknown("nominal", nominal, _NOMINAL_KEYS)
    controllers = study.get("controllers")
    if not isinstance(controllers, list) or not controllers:
        raise ConfigError("study.controllers", "a non-empty list of controller names")
    for i, c in enumerate(controllers):
        if c not in CONTROLLERS:
            raise ConfigError(f"study.controllers[{i}]",
                              f"unknown controller {c!r}; expected one of {sorted(CONTROLLERS)}")
    if len(set(controllers)) != len(controllers):
        raise ConfigError("study.controllers", "names a controller twice")
    trajectory = nominal.get("trajectory", "circle")
    if trajectory not in TRAJECTORY_NAMES:
        raise ConfigError("nominal.trajectory", f"{trajectory!r}; expected one of "
                                                f"{TRAJECTORY_NAMES}")
    scheme = nominal.get("scheme", "multirate")
    if scheme not in SCHEMES:
        raise ConfigError("nominal.scheme", f"{scheme!r}; expected one of {SCHEMES}")
    sweeps = []
    raw_sweeps = data.get("sweep", [])
    if not isinstance(raw_sweeps, list) or not raw_sweeps:
        raise ConfigError("sweep", "at least one [[sweep]] table")
    for i, sw in enumerate(raw_sweeps):
        where = f"sweep[{i}]"
        _unknown(where, sw, _SWEEP_KEYS)
        kind = sw.get("kind")
        if kind not in SWEEP_KINDS:
            raise ConfigError(f"{where}.kind", f"unknown sweep {kind!r}; expected one of "
                                               f"{sorted(SWEEP_KINDS)}")
        levels = sw.get("levels")
        if not isinstance(levels, list) or not levels:
            raise ConfigError(f"{where}.levels", "a non-empty list of numbers")
        _, lo, hi = SWEEP_KINDS[kind]
        checked = tuple(float(_number(f"{where}.levels[{j}]", x, lo, hi,
                                      integer=kind == "trajectory"))
                        for j, x in enumerate(levels))
        jitter = float(_number(f"{where}.jitter", sw.get("jitter", 0.05), 0.0, 0.5))
        sweeps.append(Sweep(kind, checked, jitter))
    return StudyConfig(
        name=str(study.get("name", Path(source).stem or "study")),
        duration=float(_number("study.duration", study.get("duration", 5.0), 0.05, 600)),
        replicates=int(_number("study.replicates", study.get("replicates", 3), 1, 1000,
                               integer=True)),
        seed=int(_number("study.seed", study.get("seed", 0), 0, 2**31, integer=True)),
        tolerance_mm=float(_number("study.tolerance_mm", study.get("tolerance_mm", 5.0),
                                   1e-6, 1e4)),
        controllers=tuple(controllers),
        noise_variance=float(_number("nominal.noise_variance",
                                     nominal.get("noise_variance", 1e-3), 0, 1e-2)),
        sample_period=float(_number("nominal.sample_period",
                                    nominal.get("sample_period", 1e-3), 1e-4, 2e-2)),
        trajectory=trajectory,
        sweeps=tuple(sweeps),
        scheme=scheme,
        source=source,
        raw=data,
    )


def load_config(path: str | Path) -> StudyConfig:
    """Read and check a study file.

    Raises:
        ConfigError: naming the key at fault.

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
    return parse_config(data, str(path))
