"""A robot named the way a user names one: a mass model, a URDF, or a robot file.

``distributed`` and ``lumped`` are the paper's robot (Table II) with either mass model; a
URDF with ``<loop_joint>`` closures is a Delta, one without is a serial arm; a ``.toml``
file with a ``[robot]`` table is a robot file (as ``delta-pin identify`` writes, and as
``studies/robots/`` holds): its parameters, friction and joint convention. These are the
calls behind the command line's ``--model`` and ``--friction``, for scripts too.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from ..exceptions import ParameterError
from .model import DeltaModel
from .parameters import FrictionParameters
from .robot_file import RobotSpec, parse_robot
from .serial import SerialModel
from .urdf_extensions import read_text
from .urdf_writer import urdf_text

#: The models named by a word: the paper's robot with either mass model.
MASS_MODELS = ("distributed", "lumped")


def robot_file(path: str | Path, option: str = "--model") -> RobotSpec:
    """The robot of a TOML file's ``[robot]`` table.

    Its model is built when first asked for, so reading only its friction builds none.

    Raises:
        ParameterError: naming ``option`` and the file, when it is missing, not TOML, or has
            no ``[robot]`` table.

    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError(option, str(path), "an existing robot TOML file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(option, str(path), f"a TOML file with a [robot] table ({exc})"
                             ) from None
    if "robot" not in data:
        raise ParameterError(option, str(path), "a TOML file with a [robot] table")
    return parse_robot(data["robot"], path.parent)


def load_robot(path: str | Path) -> DeltaModel:
    """The :class:`DeltaModel` of a robot file, with its joint convention on it.

    ``model.joint_convention`` maps the robot's own joint angles to the model's
    (:class:`~delta_pin.robot.robot_file.JointConvention`).
    """
    return robot_file(path, "path").nominal_model


def _known_inertia(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        known = [float(x) for x in text.split(",")]
    except ValueError:
        raise ParameterError("--inertia", text, "one number or a comma-separated number per "
                                                "joint [kg m^2]") from None
    if not all(math.isfinite(x) and x > 0 for x in known):
        raise ParameterError("--inertia", text, "positive inertias [kg m^2]")
    return known


def load_model(spec: str, joints: str | None = None, inertia: str | None = None):
    """The model ``spec`` names: a mass model, a robot TOML, a Delta URDF or a serial URDF.

    ``joints`` (comma-separated) names a serial URDF's joints; ``inertia`` (one value, or
    one per joint, comma-separated) replaces the known I.

    Raises:
        ParameterError: naming the option and what it takes.

    """
    known = _known_inertia(inertia)
    if spec.endswith(".toml"):
        return robot_file(spec).nominal_model
    if spec in MASS_MODELS:
        if joints:
            raise ParameterError("--joints", joints, "nothing for the Delta models")
        if known is None:
            return DeltaModel.from_parameters(mass_model=spec)
        return DeltaModel(urdf_text(mass_model=spec), source=f"generated:{spec}",
                          known_inertia=known[0] if len(known) == 1 else known,
                          mass_model=spec)
    path = Path(spec)
    if not path.is_file():
        raise ParameterError("--model", spec, "distributed, lumped or the path of a URDF file")
    if "<loop_joint" in read_text(path, "--model"):
        kw = {} if known is None else {"known_inertia": known[0] if len(known) == 1 else known}
        return DeltaModel.from_urdf(path, **kw)
    names = None if joints is None else [j.strip() for j in joints.split(",")]
    return SerialModel(path, joints=names, known_inertia=known)


def load_friction(spec: str | None, n_joints: int, model_spec: str = "") -> FrictionParameters:
    """The friction ``spec`` names: ``default`` (Table I), ``none`` or a JSON file.

    None takes a robot file's own friction when ``model_spec`` is one, else Table I.

    Raises:
        ParameterError: naming ``--friction`` and what it takes.

    """
    if spec is None:
        if model_spec.endswith(".toml"):
            return robot_file(model_spec).friction_parameters
        spec = "default"
    if spec == "none":
        return FrictionParameters.none(n_joints)
    if spec == "default":
        if n_joints != 3:
            raise ParameterError("--friction", spec, f"none or a JSON file for a "
                                                     f"{n_joints}-joint robot (Table I has 3)")
        return FrictionParameters()
    path = Path(spec)
    if not path.is_file():
        raise ParameterError("--friction", spec, "default, none or a JSON file of gamma1..6")
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError("--friction", spec, f"a JSON file of gamma1..6 ({exc})") from None
    if not isinstance(data, dict):
        raise ParameterError("--friction", spec, "a JSON object with keys gamma1..gamma6")
    return FrictionParameters.from_dict(data)


def closed_chain_model(spec: str) -> tuple[DeltaModel, FrictionParameters]:
    """``(model, friction)`` of a closed chain, for excitation and identification.

    From a mass model, a Delta URDF (Table I's friction) or a robot TOML (its own).

    Raises:
        ParameterError: for a model that is not a closed chain.

    """
    if spec.endswith(".toml"):
        robot = robot_file(spec)
        return robot.nominal_model, robot.friction_parameters
    model = load_model(spec)
    if not getattr(model, "closures", None):
        raise ParameterError("--model", spec, "a closed chain (a Delta URDF with loop_joint "
                                              "closures); identification here is for "
                                              "closed chains")
    return model, FrictionParameters()
