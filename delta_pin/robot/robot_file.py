"""The robot a study runs on: the paper's, one of other parameters, or a Delta URDF.

``[robot]`` holds ``parameters = { ... }`` (any :class:`DeltaParameters` field, SI units,
the payload and the arms' mass distribution included) and ``friction = { ... }``
(:class:`FrictionParameters` fields), or ``urdf = "path"`` (a Delta with ``<loop_joint>``
closures, relative to the study file) with an optional ``friction``. A real robot's file
also declares its own joint convention, ``joint_sign`` and ``joint_offset``
(theta_model = sign q + offset per joint, :class:`JointConvention`), and its motors'
``torque_limit`` [N m] (the default of a study's actuator chain). The plant, computed
torque's models, the known I and every mismatch level derive from it.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError, DeltaPinError, ParameterError
from .convention import IDENTITY, JointConvention
from .kinematics import DeltaGeometry
from .model import DeltaModel
from .parameters import DeltaParameters, FrictionParameters
from .urdf_extensions import read_text

#: The parameters a mass sweep scales, and the inertias that scale with them.
MASSES = ("upper_arm_mass", "lower_arm_mass", "platform_mass", "elbow_mass")
SCALED_WITH = {"upper_arm_inertia": "upper_arm_mass", "lower_arm_inertia": "lower_arm_mass"}
#: The keys a [robot] table takes.
ROBOT_KEYS = ("file", "parameters", "friction", "urdf", "joint_sign", "joint_offset",
              "torque_limit")




@dataclass(frozen=True)
class RobotSpec:
    """A study's robot as plain data (it travels to workers).

    Attributes:
        parameters: :class:`DeltaParameters` fields that differ from Table II.
        friction: :class:`FrictionParameters` fields that differ from Table I (lists as
            tuples).
        urdf: the text of a Delta URDF, when the robot is given by a file (then
            ``parameters`` is empty).
        urdf_source: where that text came from.
        convention: the robot's own joint convention (the identity for the paper's).
        torque_limit: the motors' declared limits [N m], one per joint, or None.

    """

    parameters: tuple[tuple[str, float], ...] = ()
    friction: tuple[tuple[str, object], ...] = ()
    urdf: str | None = None
    urdf_source: str = ""
    convention: JointConvention = IDENTITY
    torque_limit: tuple[float, ...] | None = None

    def __getstate__(self) -> dict:
        """Only the fields travel (not the models cached on first use)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @property
    def by_parameters(self) -> bool:
        """True unless the robot was given by a URDF."""
        return self.urdf is None

    @cached_property
    def delta_parameters(self) -> DeltaParameters | None:
        """The robot's parameters (None for a URDF robot)."""
        return DeltaParameters().replace(**dict(self.parameters)) if self.by_parameters \
            else None

    @cached_property
    def friction_parameters(self) -> FrictionParameters:
        """The robot's declared friction."""
        return FrictionParameters().replace(**dict(self.friction)) if self.friction \
            else FrictionParameters()

    @cached_property
    def nominal_model(self) -> DeltaModel:
        """The robot's exact model without payload."""
        return self.plant_model(0.0)

    def plant_model(self, payload: float) -> DeltaModel:
        """A fresh exact plant model carrying ``payload`` kg more on its platform.

        The robot's own payload (its file's ``payload_mass``) stays; the model carries the
        robot's joint convention.
        """
        if self.by_parameters:
            p = self.delta_parameters
            model = DeltaModel.from_parameters(p.replace(payload_mass=p.payload_mass + payload))
        elif payload:
            raise ConfigError("robot.urdf", "a payload needs a robot given by parameters")
        else:
            model = DeltaModel(self.urdf, source=self.urdf_source)
        model.joint_convention = self.convention
        return model

    @cached_property
    def geometry(self) -> DeltaGeometry:
        """The robot's kinematics."""
        if self.by_parameters:
            return DeltaGeometry.from_parameters(self.delta_parameters)
        return self.nominal_model.geometry

    @cached_property
    def known_inertia(self) -> np.ndarray:
        """The robot's known I (3, 3) [kg m^2], Eq. (3)'s formula on its own values."""
        if self.by_parameters:
            return self.delta_parameters.known_inertia_matrix
        return np.asarray(self.nominal_model.known_inertia, dtype=float)

    def belief(self, mass_factors: tuple[float, ...]) -> DeltaParameters | None:
        """The controller's belief: the robot's masses times ``mass_factors``."""
        if not self.by_parameters:
            return None
        p = self.delta_parameters
        factors = dict(zip(MASSES, mass_factors, strict=True))
        changes = {m: getattr(p, m) * f for m, f in factors.items()}
        for inertia, mass in SCALED_WITH.items():  # a given inertia scales with its mass
            if getattr(p, inertia) is not None:
                changes[inertia] = getattr(p, inertia) * factors[mass]
        return p.replace(**changes)

    def describe(self) -> dict[str, object]:
        """Plain data for records and the study's fingerprint.

        A convention or a torque limit is recorded only when the robot declares one, so the
        records of a robot without them read as before they existed.
        """
        out: dict[str, object] = (
            {"parameters": self.delta_parameters.as_dict()} if self.by_parameters
            else {"urdf": self.urdf_source})
        out["friction"] = self.friction_parameters.as_dict()
        if not self.convention.is_identity:
            out["joint_convention"] = self.convention.describe()
        if self.torque_limit is not None:
            out["torque_limit_n_m"] = list(self.torque_limit)
        return out


PAPER_ROBOT = RobotSpec()


def _plain(value: object) -> object:
    return tuple(value) if isinstance(value, list) else value


def parse_robot(table: object, folder: Path) -> RobotSpec:
    """Check a ``[robot]`` table (paths relative to ``folder``).

    Raises:
        ConfigError: naming the key (``robot.parameters.lower_arm_length``) and what was
            expected; a URDF without closures is "not a Delta".

    """
    if table is None:
        return PAPER_ROBOT
    if not isinstance(table, Mapping):
        raise ConfigError("robot", "must be a table")
    extra = sorted(set(table) - set(ROBOT_KEYS))
    if extra:
        raise ConfigError(f"robot.{extra[0]}", f"unknown key; expected one of {list(ROBOT_KEYS)}")
    if "file" in table:  # a robot file's [robot] table, this table's keys on top of it
        table, folder = _merged_with_file(table, folder)
    convention = _convention(table)
    limit = _torque_limit(table.get("torque_limit"))
    if "urdf" in table and "parameters" in table:
        raise ConfigError("robot", "give either parameters or urdf, not both")
    friction = table.get("friction", {})
    if not isinstance(friction, Mapping):
        raise ConfigError("robot.friction", "must be a table of FrictionParameters fields")
    names = {f.name for f in dataclasses.fields(FrictionParameters)}
    for key in friction:
        if key not in names:
            raise ConfigError(f"robot.friction.{key}", f"unknown field; expected one of "
                                                       f"{sorted(names)}")
    friction_items = tuple((k, _plain(v)) for k, v in friction.items())
    try:
        FrictionParameters().replace(**dict(friction_items))
    except (DeltaPinError, TypeError, ValueError) as exc:
        raise ConfigError("robot.friction", str(exc)) from None
    if "urdf" in table:
        path = table["urdf"]
        if not isinstance(path, str):
            raise ConfigError("robot.urdf", f"{path!r}; expected the path of a Delta URDF")
        full = (folder / path).resolve()
        if not full.is_file():
            raise ConfigError("robot.urdf", f"no such file {full}")
        try:
            text = read_text(full, "robot.urdf")
            DeltaModel(text, source=str(full))
        except DeltaPinError as exc:
            raise ConfigError("robot.urdf", f"{full}: {exc}") from None
        return RobotSpec((), friction_items, text, str(full), convention, limit)
    parameters = table.get("parameters", {})
    if not isinstance(parameters, Mapping):
        raise ConfigError("robot.parameters", "must be a table of DeltaParameters fields")
    fields = {f.name for f in dataclasses.fields(DeltaParameters)}
    for key, value in parameters.items():
        if key not in fields:
            raise ConfigError(f"robot.parameters.{key}", f"unknown field; expected one of "
                                                         f"{sorted(fields)}")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"robot.parameters.{key}", f"{value!r} is not a number (SI "
                                                         "units)")
    items = tuple((k, float(v)) for k, v in parameters.items())
    try:
        DeltaParameters().replace(**dict(items))
    except DeltaPinError as exc:
        key = getattr(exc, "name", None)
        where = f"robot.parameters.{key}" if key in fields else "robot.parameters"
        raise ConfigError(where, str(exc)) from None
    return RobotSpec(items, friction_items, convention=convention, torque_limit=limit)


def _merged_with_file(table: Mapping, folder: Path, depth: int = 0) -> tuple[dict, Path]:
    """``file``'s [robot] table with ``table``'s other keys over it, and the file's folder.

    A ``parameters`` or ``friction`` table is merged key by key; the file's relative paths
    stay relative to the file; a file may itself name a file (eight deep at most).
    """
    if depth >= 8:
        raise ConfigError("robot.file", f"{table['file']!r}: robot files name each other "
                                        "more than eight deep (a circle?)")
    path = table["file"]
    if not isinstance(path, str):
        raise ConfigError("robot.file", f"{path!r}; expected the path of a robot TOML file")
    full = (folder / path).resolve()
    if not full.is_file():
        raise ConfigError("robot.file", f"no such file {full}")
    try:
        data = tomllib.loads(full.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError("robot.file", f"{full} is not valid TOML ({exc})") from None
    base = data.get("robot")
    if not isinstance(base, Mapping):
        raise ConfigError("robot.file", f"{full} has no [robot] table")
    folder = full.parent
    if "file" in base:
        base, folder = _merged_with_file(base, folder, depth + 1)
    merged = dict(base)
    for key, value in table.items():
        if key == "file":
            continue
        if key in ("parameters", "friction") and isinstance(value, Mapping):
            merged[key] = {**base.get(key, {}), **value}
        else:
            merged[key] = value
    return merged, folder


def _convention(table: Mapping) -> JointConvention:
    """The table's ``joint_sign`` and ``joint_offset`` (the identity where left out)."""
    sign = table.get("joint_sign", list(IDENTITY.sign))
    offset = table.get("joint_offset", list(IDENTITY.offset))
    try:
        return JointConvention(tuple(sign) if isinstance(sign, list) else sign,
                               tuple(offset) if isinstance(offset, list) else offset)
    except ParameterError as exc:
        raise ConfigError(f"robot.{exc.name.split('[')[0]}", str(exc)) from None


def _torque_limit(value: object) -> tuple[float, ...] | None:
    """The table's ``torque_limit``: one positive value or three [N m], as three."""
    if value is None:
        return None
    values = value if isinstance(value, list) else [value]
    if len(values) not in (1, 3) or not all(
            not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)
            and v > 0 for v in values):
        raise ConfigError("robot.torque_limit", f"{value!r}; expected one positive limit or "
                                                "three [N m]")
    return tuple(float(v) for v in values) * (3 if len(values) == 1 else 1)
