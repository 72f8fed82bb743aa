"""Read what tree URDF parsers drop: ``<loop_joint>`` closures and ``<transmission>`` actuators.

Pinocchio's URDF parser and yourdfpy both ignore the top-level ``<loop_joint>`` element
(docs/pinocchio-notes.md), so the closures are read here, from the same text, and checked
against the links the file declares.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import ModelError

_DRAKE_NS = "{http://drake.mit.edu}"


@dataclass(frozen=True)
class LoopClosure:
    """A spherical loop closure: a point fixed in ``link1`` coincides with one in ``link2``.

    Attributes:
        name: the loop_joint's name.
        link1, link2: the two link names.
        xyz1, xyz2: the point in each link's frame [m].
        rpy1, rpy2: orientation of the closure frame in each link [rad] (unused by a
            spherical closure beyond its placement).

    """

    name: str
    link1: str
    xyz1: tuple[float, float, float]
    rpy1: tuple[float, float, float]
    link2: str
    xyz2: tuple[float, float, float]
    rpy2: tuple[float, float, float]


@dataclass(frozen=True)
class ActuatorSpec:
    """An actuated joint declared by a ``<transmission>``.

    Attributes:
        joint: the actuated joint's name.
        rotor_inertia: Drake's ``rotor_inertia`` [kg m^2] (0 when absent).
        gear_ratio: Drake's ``gear_ratio`` [-] (1 when absent).

    """

    joint: str
    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0

    @property
    def armature(self) -> float:
        """Rotor inertia reflected to the joint, gear_ratio^2 rotor_inertia [kg m^2]."""
        return self.gear_ratio**2 * self.rotor_inertia


@dataclass(frozen=True)
class UrdfExtensions:
    """Closures and actuators read from one URDF text."""

    robot_name: str
    closures: tuple[LoopClosure, ...]
    actuators: tuple[ActuatorSpec, ...]


def _triple(element: ET.Element, attribute: str, where: str) -> tuple[float, float, float]:
    text = element.get(attribute, "0 0 0")
    try:
        values = tuple(float(x) for x in text.split())
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ModelError(where, f"{attribute}={text!r} is not three finite numbers")
    return values  # type: ignore[return-value]


def _float_value(element: ET.Element | None, where: str, default: float) -> float:
    if element is None:
        return default
    text = element.get("value", element.text or "")
    try:
        value = float(text)
    except ValueError:
        raise ModelError(where, f"value {text!r} is not a number") from None
    if not math.isfinite(value) or value < 0.0:
        raise ModelError(where, f"value {value!r} must be a non-negative finite number")
    return value


#: The numbers urdfdom reads, per element path under a link or a joint: (attribute, count,
#: required). An attribute urdfdom cannot parse it drops with the whole element (an
#: inertial, a visual) and a message on stderr, and the model loads without it (an inertia
#: of "nan" or "0,01" gave a link no inertia): every one is checked here first.
_POSE = (("xyz", 3, False), ("rpy", 3, False))
_GEOMETRY = {"geometry/box": (("size", 3, True),),
             "geometry/cylinder": (("radius", 1, True), ("length", 1, True)),
             "geometry/sphere": (("radius", 1, True),),
             "geometry/mesh": (("scale", 3, False),)}
_NUMBERS = {
    "link": {"inertial/origin": _POSE,
             "inertial/inertia": tuple((a, 1, True) for a in ("ixx", "ixy", "ixz", "iyy",
                                                               "iyz", "izz")),
             **{f"{part}/{path}": spec for part in ("visual", "collision")
                for path, spec in {"origin": _POSE, **_GEOMETRY}.items()}},
    "joint": {"origin": (("xyz", 3, False), ("rpy", 3, False)),
              "axis": (("xyz", 3, False),),
              "limit": (("lower", 1, False), ("upper", 1, False), ("effort", 1, False),
                        ("velocity", 1, False)),
              "dynamics": (("damping", 1, False), ("friction", 1, False))},
}


def _check_numbers(root: ET.Element) -> None:
    """Every number of the links' inertials and the joints is finite and parses.

    Raises:
        ModelError: naming the element, the attribute and its text.

    """
    for tag, paths in _NUMBERS.items():
        for element in root.findall(tag):
            for path, attributes in paths.items():
                for child in element.findall(path):
                    where = f'<{tag} name="{element.get("name")}"> <{path}>'
                    for attribute, count, required in attributes:
                        text = child.get(attribute)
                        if text is None:
                            if required:
                                raise ModelError(where, f"has no {attribute}")
                            continue
                        try:
                            values = [float(x) for x in text.split()]
                        except ValueError:
                            values = []
                        if len(values) != count or not all(map(math.isfinite, values)):
                            expected = ("a finite number" if count == 1
                                        else f"{count} finite numbers")
                            raise ModelError(where, f"{attribute}={text!r} is not {expected} "
                                                    "(decimals with a point, not a comma)")


def read_text(path: Path, what: str = "URDF") -> str:
    """The text of a URDF file, or a :class:`ModelError` for a file that is not text.

    Args:
        path: the file.
        what: how the file is named in the message (an option such as ``--model``).

    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ModelError(f"{what} {path}", f"is not a text file (byte {exc.start} is not "
                                           "UTF-8); expected a URDF (XML)") from None


def read_urdf_extensions(text: str) -> UrdfExtensions:
    """Parse and check the closures, actuators and masses of a URDF given as text.

    Raises:
        ModelError: naming the element when a loop_joint is not spherical or names a
            missing link, when there are no closures or no transmissions, when a
            transmission names a missing joint, or when a link's mass is not positive.

    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError("URDF", f"is not well-formed XML ({exc})") from exc
    if root.tag != "robot":
        raise ModelError("URDF", f"root element is <{root.tag}>, expected <robot>")
    links = {link.get("name") for link in root.findall("link")}
    joints = {joint.get("name") for joint in root.findall("joint")}

    closures = []
    elements = root.findall("loop_joint")
    if not elements:  # first: a tree robot given as a Delta fails on this, not on its masses
        raise ModelError("URDF", f"robot {root.get('name', '?')!r} has no <loop_joint> "
                                 "closures: not a Delta (a Delta needs one spherical closure "
                                 "per arm; a serial arm is read with --joints instead)")
    seen: dict[str, int] = {}
    for element in elements:
        name = element.get("name", "?")
        where = f'<loop_joint name="{name}">'
        if name in seen:
            raise ModelError(where, f"appears twice (loop_joint {seen[name] + 1} and "
                                    f"{len(seen) + 1}); each closure needs its own name")
        seen[name] = len(seen)
        if element.get("type") != "spherical":
            raise ModelError(where, f"type={element.get('type')!r}; only 'spherical' "
                                    "closures are supported")
        ends = []
        for tag in ("link1", "link2"):
            end = element.find(tag)
            if end is None:
                raise ModelError(where, f"has no <{tag}> child")
            link = end.get("link")
            if link not in links:
                raise ModelError(f"{where} <{tag} link=\"{link}\">",
                                 f"names a link that the URDF does not declare "
                                 f"(links: {', '.join(sorted(x for x in links if x))})")
            ends.append((link, _triple(end, "xyz", f"{where} <{tag}>"),
                         _triple(end, "rpy", f"{where} <{tag}>")))
        (l1, x1, r1), (l2, x2, r2) = ends
        twin = next((c for c in closures if {c.link1, c.link2} == {l1, l2}), None)
        if twin is not None:
            raise ModelError(where, f"closes the same links ({l1}, {l2}) as "
                                    f'<loop_joint name="{twin.name}">; each arm needs its '
                                    "own closure")
        closures.append(LoopClosure(name, l1, x1, r1, l2, x2, r2))

    _check_numbers(root)
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        if mass is not None:
            where = f'<link name="{link.get("name")}"> <mass>'
            value = _float_value(mass, where, 0.0)
            if value <= 0.0:
                raise ModelError(where, f"mass {value!r} kg must be positive "
                                        "(omit <inertial> for a massless link)")


    actuators = []
    for element in root.findall("transmission"):
        tname = element.get("name", "?")
        where = f'<transmission name="{tname}">'
        joint = element.find("joint")
        if joint is None or joint.get("name") not in joints:
            missing = None if joint is None else joint.get("name")
            raise ModelError(where, f"names joint {missing!r}, which the URDF does not declare")
        actuator = element.find("actuator")
        rotor = gear = None
        if actuator is not None:
            rotor = actuator.find(f"{_DRAKE_NS}rotor_inertia")
            gear = actuator.find(f"{_DRAKE_NS}gear_ratio")
        actuators.append(ActuatorSpec(
            joint=joint.get("name"),  # type: ignore[arg-type]
            rotor_inertia=_float_value(rotor, f"{where} <drake:rotor_inertia>", 0.0),
            gear_ratio=_float_value(gear, f"{where} <drake:gear_ratio>", 1.0),
        ))
    if not actuators:
        raise ModelError("URDF", "has no <transmission> elements: the actuated joints are "
                                 "unknown")
    return UrdfExtensions(root.get("name", ""), tuple(closures), tuple(actuators))
