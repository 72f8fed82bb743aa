"""The robot a study runs on: the paper's, one of other parameters, or a Delta URDF.

``[robot]`` holds ``parameters = { ... }`` (any :class:`DeltaParameters` field, SI units)
and ``friction = { ... }`` (:class:`FrictionParameters` fields), or ``urdf = "path"`` (a
Delta with ``<loop_joint>`` closures, relative to the study file) with an optional
``friction``. The plant, computed torque's models, the known I and every mismatch level
derive from it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError, DeltaPinError
from .kinematics import DeltaGeometry
from .model import DeltaModel
from .parameters import DeltaParameters, FrictionParameters
from .urdf_extensions import read_text

#: The parameters a mass sweep scales.
MASSES = ("upper_arm_mass", "lower_arm_mass", "platform_mass", "elbow_mass")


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

    """

    parameters: tuple[tuple[str, float], ...] = ()
    friction: tuple[tuple[str, object], ...] = ()
    urdf: str | None = None
    urdf_source: str = ""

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
        """A fresh exact plant model carrying ``payload`` kg on its platform."""
        if self.by_parameters:
            return DeltaModel.from_parameters(self.delta_parameters.replace(payload_mass=payload))
        if payload:
            raise ConfigError("robot.urdf", "a payload needs a robot given by parameters")
        return DeltaModel(self.urdf, source=self.urdf_source)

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
        return p.replace(**{m: getattr(p, m) * f for m, f in zip(MASSES, mass_factors,
                                                                    strict=True)})

    def describe(self) -> dict[str, object]:
        """Plain data for records and the study's fingerprint."""
        if self.by_parameters:
            return {"parameters": self.delta_parameters.as_dict(),
                    "friction": self.friction_parameters.as_dict()}
        return {"urdf": self.urdf_source, "friction": self.friction_parameters.as_dict()}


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
    extra = sorted(set(table) - {"parameters", "friction", "urdf"})
    if extra:
        raise ConfigError(f"robot.{extra[0]}", "unknown key; expected parameters, friction "
                                               "or urdf")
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
        return RobotSpec((), friction_items, text, str(full))
    parameters = table.get("parameters", {})
    if not isinstance(parameters, Mapping):
        raise ConfigError("robot.parameters", "must be a table of DeltaParameters fields")
    fields = {f.name for f in dataclasses.fields(DeltaParameters)} - {"payload_mass"}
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
    return RobotSpec(items, friction_items)
