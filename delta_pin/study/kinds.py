"""Controller kinds a study can name, each declared once with its parameters.

A kind is a name, a frozen dataclass of parameters (each field with its unit, valid range
or choices, and meaning in ``metadata``) and a builder ``build(context, params)``. The
study loader checks a ``[controllers.<label>]`` table against the dataclass, the README's
table of parameters is generated from it (:func:`parameters_markdown`; a test keeps the two
in step) and every error message names the key and the range. Adding a kind is one
:func:`register_kind` call; nothing else lists the kinds.

A user's controller is ``type = "package.module:factory"``: a callable
``factory(context, **params) -> Controller``. It may declare its own parameters the same
way by carrying a ``parameters`` attribute (a frozen dataclass made with :func:`param`).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ..controllers import (
    CompensatedPD,
    ComputedTorqueController,
    PDController,
    VirtualSensorController,
)
from ..controllers.base import DISCRETISATIONS, Controller, PDGains
from ..controllers.virtual_sensor import COMPENSATION_SIGNS
from ..exceptions import ConfigError
from ..model import DeltaModel
from ..observers import AdaptiveGain, ObserverGains
from ..observers.estimators import ESTIMATORS, EstimatorTuning
from ..observers.super_twisting import Z2_FORMS
from ..parameters import FrictionParameters


def param(default: object, unit: str, valid: tuple, doc: str, scale: str = "linear",
          tune: tuple[float, float] | None = None) -> object:
    """A parameter field: its default, unit, valid range ``(lo, hi)`` or choices, meaning.

    ``valid`` is ``(lo, hi)`` (inclusive) for a number, a tuple of strings for a choice, or
    ``(False, True)`` for a flag. ``tune`` is the range a tuner searches (inside ``valid``)
    and ``scale`` (``linear`` or ``log``) how it searches it; a parameter without ``tune``
    cannot be tuned.
    """
    if tune is not None and not (valid[0] <= tune[0] < tune[1] <= valid[1]):
        raise ValueError(f"tuning range {tune} is outside the valid range {valid}")
    if scale not in ("linear", "log"):
        raise ValueError(f"scale {scale!r}; expected linear or log")
    return field(default=default, metadata={"unit": unit, "valid": valid, "doc": doc,
                                            "scale": scale, "tune": tune})


# --- the parameters of the built-in kinds ------------------------------------------------


@dataclass(frozen=True)
class PDParameters:
    """The PD of Eq. (19) (torque units, docs/reading-the-paper.md "PD units")."""

    kp: float = param(25.0, "N m/rad", (0.0, 1e4), "proportional gain k_p", "log", (2.0, 500.0))
    kd: float = param(1.0, "N m s/rad", (0.0, 1e3), "derivative gain k_d", "log", (0.05, 20.0))
    n: float = param(100.0, "rad/s", (1.0, 1e5), "derivative filter bandwidth N", "log",
                     (20.0, 2000.0))
    discretisation: str = param("backward_euler", "-", DISCRETISATIONS,
                                "how N s / (s + N) is sampled")

    def pd_gains(self) -> PDGains:
        """The PD gains."""
        return PDGains(self.kp, self.kd, self.n, self.discretisation)


@dataclass(frozen=True)
class ComputedTorqueParameters(PDParameters):
    """Computed torque: the PD's poles in acceleration units, through a model."""

    model: str = param("belief", "-", ("exact", "belief", "lumped"),
                       "the model it knows: the plant's own, the controller's belief "
                       "(sweeps make it wrong), or the paper's lumped model of the belief")
    friction: str = param("belief", "-", ("exact", "belief", "none"),
                          "the friction it compensates: the plant's, the robot's declared "
                          "one (sweeps do not change it), or none")


@dataclass(frozen=True)
class CompensationParameters(PDParameters):
    """A PD minus k times an estimate of zeta (Section 5)."""

    adaptive: bool = param(True, "-", (False, True), "the adaptive gain of Eq. (18) (else k = 1)")
    kt: float = param(0.1, "-", (1e-6, 0.999999), "kt of Eq. (18)", "linear", (0.01, 0.99))
    e_max: float = param(1.0, "rad", (1e-6, 10.0), "e_max of Eq. (18)")
    compensation_sign: str = param("corrected", "-", COMPENSATION_SIGNS,
                                   "tau = tau_PD - k zeta_hat (corrected) or + (as printed)")

    def adaptive_gain(self) -> AdaptiveGain:
        """The gain of Eq. (18), or k = 1."""
        return AdaptiveGain(kt=self.kt, e_max=self.e_max, enabled=self.adaptive)


@dataclass(frozen=True)
class VirtualSensorParameters(CompensationParameters):
    """The paper's virtual sensor: the super-twisting observer of Eqs. (5)-(6), (16)."""

    lambda1: float = param(50.0, "rad^(1/2)/s", (1e-6, 1e6), "observer gain lambda_1", "log",
                           (5.0, 500.0))
    lambda2: float = param(5000.0, "rad/s^2", (1e-6, 1e9), "observer gain lambda_2 (rad^(1/2)/s^2 "
                           "as printed)", "log", (100.0, 1e5))
    rho: float = param(100.0, "rad/s^2", (1e-6, 1e9), "the assumed bound of Eq. (8)", "log")
    z2_form: str = param("as_printed", "-", Z2_FORMS, "z2 of Eq. (6): as printed or standard")
    x1_hat0: float = param(0.5, "rad", (-3.2, 3.2), "initial position estimate")


@dataclass(frozen=True)
class EstimatorParameters(CompensationParameters):
    """A practitioner's estimator behind the same PD, knowing only I and theta."""

    adaptive: bool = param(False, "-", (False, True), "the adaptive gain of Eq. (18) (else k = 1)")
    bandwidth: float = param(EstimatorTuning().bandwidth, "rad/s", (1.0, 1e5),
                             "the estimator's bandwidth w_o", "log", (30.0, 2000.0))
    rho: float = param(EstimatorTuning().rho, "rad/s^2", (1e-3, 1e9),
                       "design bound on |zeta / I| (the sliding-mode gains follow)", "log",
                       (100.0, 1e5))

    def tuning(self) -> EstimatorTuning:
        """The estimator's tuning."""
        return EstimatorTuning(bandwidth=self.bandwidth, rho=self.rho)


# --- what a controller is built from ------------------------------------------------------


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may know when it is built for one run.

    Attributes:
        sample_period: T [s].
        known_inertia: I (3, 3) [kg m^2] the estimators use (the belief's, jittered by an
            ``inertia`` sweep).
        belief_parameters: the controller's belief of the robot's parameters (``mass``
            sweeps make it wrong), or None for a robot given by a URDF.
        friction: the belief's friction (the robot's declared one).
        plant_model: the plant's exact model (for computed torque "exact" only).
        plant_friction: the plant's friction.
        belief_urdf: the robot's URDF text when it was given by a file.

    ``model`` is the belief as a :class:`DeltaModel`, built on first use.

    """

    sample_period: float
    known_inertia: np.ndarray
    belief_parameters: object | None
    friction: FrictionParameters
    plant_model: DeltaModel
    plant_friction: FrictionParameters
    belief_urdf: str | None = None

    @cached_property
    def model(self) -> DeltaModel:
        """The controller's belief of the robot (distributed masses)."""
        return self.belief_model("distributed")

    def belief_model(self, mass_model: str) -> DeltaModel:
        """The belief with the ``distributed`` or ``lumped`` mass model."""
        if self.belief_parameters is not None:
            return DeltaModel.from_parameters(self.belief_parameters, mass_model)
        if mass_model == "lumped":
            raise ConfigError("robot.urdf", "a robot given by a URDF has no lumped model; "
                                            "give [robot] parameters for computed torque "
                                            "'lumped'")
        return DeltaModel(self.belief_urdf or "", source="robot.urdf")


@dataclass(frozen=True)
class ControllerKind:
    """A controller kind: its name, meaning, parameters, builder and what a tuner may tune.

    ``tunable`` names the parameters ``delta-pin tune`` searches by default; each has a
    ``tune`` range in its declaration.
    """

    name: str
    description: str
    parameters: type
    build: Callable[[ControllerContext, object], Controller]
    tunable: tuple[str, ...] = ()


KINDS: dict[str, ControllerKind] = {}


def register_kind(kind: ControllerKind) -> ControllerKind:
    """Declare a controller kind (the loader, docs and errors derive from it)."""
    if kind.name in KINDS:
        raise ValueError(f"controller kind {kind.name!r} is declared twice")
    KINDS[kind.name] = kind
    return kind


def _pd(ctx: ControllerContext, p: PDParameters) -> Controller:
    return PDController(p.pd_gains())


def _computed_torque(ctx: ControllerContext, p: ComputedTorqueParameters) -> Controller:
    model = (ctx.plant_model if p.model == "exact" else ctx.model if p.model == "belief"
             else ctx.belief_model("lumped"))
    friction = {"exact": ctx.plant_friction, "belief": ctx.friction, "none": None}[p.friction]
    return ComputedTorqueController(model, friction, pd=p.pd_gains())


def _virtual_sensor(ctx: ControllerContext, p: VirtualSensorParameters) -> Controller:
    observer = ObserverGains(lambda1=p.lambda1, lambda2=p.lambda2, rho=p.rho,
                             z2_form=p.z2_form, x1_hat0=p.x1_hat0)
    return VirtualSensorController(ctx.known_inertia, pd=p.pd_gains(),
                                   observer=observer, adaptive=p.adaptive_gain(),
                                   compensation_sign=p.compensation_sign)


def _estimator(name: str) -> Callable[[ControllerContext, EstimatorParameters], Controller]:
    def build(ctx: ControllerContext, p: EstimatorParameters) -> Controller:
        estimator = ESTIMATORS[name](ctx.known_inertia, p.tuning())
        return CompensatedPD(estimator, pd=p.pd_gains(), adaptive=p.adaptive_gain(),
                             compensation_sign=p.compensation_sign, name=name)

    return build


register_kind(ControllerKind("pd", "PD alone (Eq. (19))", PDParameters, _pd,
                             ("kp", "kd", "n")))
# Computed torque's outer loop has K_p = k_p / I and K_d = k_d / I: tuning k_p and k_d on a
# log scale searches its natural frequency sqrt(K_p) and damping K_d / (2 sqrt(K_p)).
register_kind(ControllerKind("computed_torque", "feedback linearisation with a model, exact "
                             "or wrong", ComputedTorqueParameters, _computed_torque,
                             ("kp", "kd")))
register_kind(ControllerKind("virtual_sensor", "the paper's virtual sensor: PD minus k "
                             "zeta_hat from the super-twisting observer",
                             VirtualSensorParameters, _virtual_sensor,
                             ("kp", "kd", "lambda1", "lambda2", "kt")))
for _name, _text, _tunable in (
        ("sto_filtered", "PD + standard super-twisting observer, low-pass equivalent "
                         "injection (Davila et al. 2005)", ("kp", "kd", "bandwidth", "rho")),
        ("levant_third_order", "PD + third-order sliding-mode observer (Levant 2003)",
         ("kp", "kd", "bandwidth", "rho")),
        ("linear_eso", "PD + linear extended-state observer (ADRC, Gao)",
         ("kp", "kd", "bandwidth")),
        ("time_delay", "PD + time-delay estimation (Hsia; Youcef-Toumi and Ito)",
         ("kp", "kd", "bandwidth"))):
    register_kind(ControllerKind(_name, _text, EstimatorParameters, _estimator(_name),
                                 _tunable))


#: The predefined labels a study can name without a table: (kind, parameters, meaning).
PREDEFINED: dict[str, tuple[str, dict[str, object], str]] = {
    "pd_only": ("pd", {}, "PD alone (Eq. (19))"),
    "computed_torque_exact": ("computed_torque", {"model": "exact", "friction": "exact"},
                              "computed torque with the plant's exact model and friction"),
    "computed_torque_model": ("computed_torque", {"model": "belief", "friction": "belief"},
                              "computed torque with the controller's (mismatched) model and "
                              "the robot's declared friction"),
    "computed_torque_lumped": ("computed_torque", {"model": "lumped", "friction": "belief"},
                               "computed torque with the paper's lumped model of the "
                               "controller's parameters and the declared friction"),
    "computed_torque_no_friction": ("computed_torque", {"model": "belief", "friction": "none"},
                                    "computed torque with the controller's model, friction "
                                    "unmodelled"),
    "virtual_sensor": ("virtual_sensor", {}, "the paper's virtual sensor: z2 as printed, "
                                             "adaptive gain"),
    "virtual_sensor_standard": ("virtual_sensor", {"z2_form": "standard"},
                                "virtual sensor with the standard z2, adaptive gain"),
    "virtual_sensor_k1": ("virtual_sensor", {"adaptive": False},
                          "virtual sensor as printed, k = 1"),
    "virtual_sensor_standard_k1": ("virtual_sensor", {"z2_form": "standard", "adaptive": False},
                                   "virtual sensor, standard z2, k = 1"),
    "sto_filtered": ("sto_filtered", {}, KINDS["sto_filtered"].description),
    "levant_third_order": ("levant_third_order", {}, KINDS["levant_third_order"].description),
    "linear_eso": ("linear_eso", {}, KINDS["linear_eso"].description),
    "time_delay": ("time_delay", {}, KINDS["time_delay"].description),
}


# --- checking a table against a declaration -----------------------------------------------


def _check_value(where: str, f: dataclasses.Field, value: object) -> object:
    valid, unit = f.metadata["valid"], f.metadata["unit"]
    units = "" if unit == "-" else f" {unit}"
    if isinstance(f.default, bool):
        if not isinstance(value, bool):
            raise ConfigError(where, f"{value!r} is not true or false")
        return value
    if isinstance(f.default, str):
        if value not in valid:
            raise ConfigError(where, f"{value!r}; expected one of {list(valid)}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, f"{value!r} is not a number{units}")
    lo, hi = valid
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(where, f"{value!r} is outside [{lo:g}, {hi:g}]{units}")
    return float(value)


def check_parameters(declaration: type, table: Mapping[str, object], where: str) -> object:
    """``table`` as an instance of the ``declaration`` dataclass, or a ConfigError."""
    fields = {f.name: f for f in dataclasses.fields(declaration)}
    values = {}
    for key, value in table.items():
        if key not in fields:
            raise ConfigError(f"{where}.{key}", f"unknown parameter; expected one of "
                                                f"{sorted(fields)}")
        values[key] = _check_value(f"{where}.{key}", fields[key], value)
    try:
        return declaration(**values)
    except ValueError as exc:  # a check in the dataclass itself
        raise ConfigError(where, str(exc)) from None


def declared_parameter(declaration: type, name: str, where: str) -> dataclasses.Field:
    """The field ``name`` of a declaration, or a ConfigError listing the fields."""
    fields = {f.name: f for f in dataclasses.fields(declaration)}
    if name not in fields:
        raise ConfigError(where, f"{name!r} is not a parameter; expected one of {sorted(fields)}")
    return fields[name]


# --- user factories ----------------------------------------------------------------------


def callable_name(factory: Callable) -> str:
    """A callable as ``module:qualname``, the form ``type`` takes in a study file."""
    return f"{getattr(factory, '__module__', '?')}:{getattr(factory, '__qualname__', '?')}"


def import_factory(spec: str, where: str, search: Path | None = None) -> Callable:
    """The callable ``package.module:factory``; ``search`` (the study's folder) is importable.

    Raises:
        ConfigError: when the module or the attribute cannot be had.

    """
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(where, f"{spec!r}; expected a built-in kind ({', '.join(KINDS)}) or "
                                 "'package.module:factory'")
    if search is not None and str(search) not in sys.path:
        sys.path.insert(0, str(search))
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # an import error of the user's module, whatever it is
        raise ConfigError(where, f"cannot import {module_name!r} ({type(exc).__name__}: "
                                 f"{exc})") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(where, f"{module_name!r} has no callable {attr!r}")
    return factory


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a study: its label, kind (or factory) and checked parameters.

    Attributes:
        label: the name it runs under in records.
        kind: a key of :data:`KINDS`, or ``package.module:factory``.
        params: the parameters as given (plain values), after checking.
        factory: the user's callable (None for a built-in kind).
        tuned: where tuned parameters came from (a ``tuned`` sub-table written by
            ``delta-pin tune``: objective, confidence interval, trials, seeds), or empty.

    """

    label: str
    kind: str
    params: tuple[tuple[str, object], ...]
    factory: Callable | None = None
    tuned: tuple[tuple[str, object], ...] = ()

    @property
    def declaration(self) -> type | None:
        """The parameters' dataclass (None for an undeclared factory)."""
        if self.factory is None:
            return KINDS[self.kind].parameters
        return getattr(self.factory, "parameters", None)

    @property
    def tunable(self) -> tuple[str, ...]:
        """The parameters a tuner searches by default (declared with a ``tune`` range)."""
        if self.factory is None:
            return KINDS[self.kind].tunable
        declaration = self.declaration
        if declaration is None:
            return ()
        return tuple(f.name for f in dataclasses.fields(declaration)
                     if f.metadata.get("tune") is not None)

    def resolved(self) -> dict[str, object]:
        """Every parameter with its value, defaults filled in (for records)."""
        declaration = self.declaration
        if declaration is None:
            return dict(self.params)
        return dataclasses.asdict(declaration(**dict(self.params)))

    def describe(self) -> dict[str, object]:
        """The spec as plain data, for records and fingerprints."""
        out: dict[str, object] = {"label": self.label, "type": self.kind,
                                  "params": self.resolved()}
        if self.tuned:
            out["tuned"] = dict(self.tuned)
        return out

    def with_parameter(self, name: str, value: object) -> ControllerSpec:
        """The same controller with one parameter changed (a gain axis)."""
        return dataclasses.replace(self, params=tuple(
            {**dict(self.params), name: value}.items()))

    def build(self, context: ControllerContext) -> Controller:
        """The controller for one run.

        Raises:
            ConfigError: when a factory returns something that is not a Controller.

        """
        if self.factory is None:
            kind = KINDS[self.kind]
            controller = kind.build(context, kind.parameters(**dict(self.params)))
        else:
            declaration = self.declaration
            params = (dataclasses.asdict(declaration(**dict(self.params)))
                      if declaration is not None else dict(self.params))
            controller = self.factory(context, **params)
            if not isinstance(controller, Controller):
                raise ConfigError(f"controllers.{self.label}.type",
                                  f"{self.kind} returned {type(controller).__name__}, not a "
                                  "delta_pin.controllers.Controller")
        controller.name = self.label
        return controller


def spec_from_table(label: str, table: Mapping[str, object], search: Path | None = None
                    ) -> ControllerSpec:
    """Check a ``[controllers.<label>]`` table (its ``type`` and parameters)."""
    where = f"controllers.{label}"
    if not isinstance(table, Mapping):
        raise ConfigError(where, "must be a table with a 'type' key")
    kind = table.get("type")
    tuned = table.get("tuned", {})
    if not isinstance(tuned, Mapping):
        raise ConfigError(f"{where}.tuned", "must be a table (written by delta-pin tune)")
    tuned = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in tuned.items())
    rest = {k: v for k, v in table.items() if k not in ("type", "tuned")}
    if callable(kind):  # a study built in Python may pass the factory itself
        factory = kind
        kind = callable_name(factory)
    elif not isinstance(kind, str):
        raise ConfigError(f"{where}.type", f"{kind!r}; expected a built-in kind "
                                           f"({', '.join(KINDS)}) or 'package.module:factory'")
    elif kind in KINDS:
        check_parameters(KINDS[kind].parameters, rest, where)
        return ControllerSpec(label, kind, tuple(rest.items()), None, tuned)
    else:
        factory = import_factory(kind, f"{where}.type", search)
    declaration = getattr(factory, "parameters", None)
    if declaration is not None:
        check_parameters(declaration, rest, where)
    return ControllerSpec(label, kind, tuple(rest.items()), factory, tuned)


def predefined_spec(label: str) -> ControllerSpec:
    """The spec of a predefined label (:data:`PREDEFINED`)."""
    kind, params, _ = PREDEFINED[label]
    return ControllerSpec(label, kind, tuple(params.items()))


# --- the documentation table ---------------------------------------------------------------


def _valid_text(f: dataclasses.Field) -> str:
    valid = f.metadata["valid"]
    if isinstance(f.default, bool):
        return "true, false"
    if isinstance(f.default, str):
        return ", ".join(valid)
    return f"[{valid[0]:g}, {valid[1]:g}]"


def _owner(declaration: type, name: str) -> type:
    """The class in ``declaration``'s bases that declares the field ``name`` last."""
    for cls in declaration.__mro__:
        if name in getattr(cls, "__annotations__", {}):
            return cls
    return declaration


def parameters_markdown() -> str:
    """The README's table of every built-in kind's parameters (generated, tested).

    A parameter shared by several kinds (the PD's gains, the compensation's) is one row
    naming every kind that has it.
    """
    from ..report_document import table_cell

    rows: dict[tuple, list[str]] = {}
    for kind in KINDS.values():
        for f in dataclasses.fields(kind.parameters):
            key = (_owner(kind.parameters, f.name).__name__, f.name, repr(f.default))
            rows.setdefault(key, [f, []])[1].append(kind.name)
    lines = ["| kinds | parameter | default | unit | valid | meaning |",
             "|---|---|---|---|---|---|"]
    for f, kinds in rows.values():
        default = str(f.default).lower() if isinstance(f.default, bool) else (
            f"{f.default:g}" if isinstance(f.default, float) else f.default)
        names = "all" if len(kinds) == len(KINDS) else ", ".join(f"`{k}`" for k in kinds)
        lines.append(f"| {names} | `{f.name}` | {default} | {f.metadata['unit']} | "
                     f"{_valid_text(f)} | {table_cell(f.metadata['doc'])} |")
    return "\n".join(lines) + "\n"
