"""Controller kinds, each declared once beside its law, and a study's controller specs.

A kind is a name, its parameter dataclass (the declaration: each field with its unit,
range or choices and meaning, :func:`delta_pin.declarations.param`), a builder
``build(context, params) -> Controller`` and what a tuner searches by default. Each
controller module registers its own kinds with :func:`register_kind`; the study loader,
the documentation's table and every error message derive from :data:`KINDS`, so a new kind
is one call in the module of its law.

A user's controller is ``type = "package.module:factory"`` in a study: a callable
``factory(context, **params) -> Controller`` that may carry a ``parameters`` attribute (a
frozen dataclass made with :func:`~delta_pin.declarations.param`) to be checked the same
way.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from ..declarations import check_parameters, parameters_markdown, tunable
from ..exceptions import ConfigError
from .base import Controller
from .context import ControllerContext


@dataclass(frozen=True)
class ControllerKind:
    """A controller kind: its name, meaning, parameters, builder and what a tuner tunes.

    ``tunable`` names the parameters ``delta-pin tune`` searches by default; each has a
    ``tune`` range in its declaration.
    """

    name: str
    description: str
    parameters: type
    build: Callable[[ControllerContext, object], Controller]
    tunable: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        missing = set(self.tunable) - set(tunable(self.parameters))
        if missing:
            raise ValueError(f"kind {self.name!r}: {sorted(missing)} have no tuning range")


KINDS: dict[str, ControllerKind] = {}


def register_kind(kind: ControllerKind) -> ControllerKind:
    """Declare a controller kind (the loader, docs and errors derive from it)."""
    if kind.name in KINDS:
        raise ValueError(f"controller kind {kind.name!r} is declared twice")
    KINDS[kind.name] = kind
    return kind


def kinds_markdown() -> str:
    """The documentation's table of every built-in kind's parameters (generated, tested)."""
    return parameters_markdown((k.name, k.parameters) for k in KINDS.values())


# --- user factories ----------------------------------------------------------------------


def callable_name(factory: Callable) -> str:
    """A callable as ``module:qualname``, the form ``type`` takes in a study file."""
    return f"{getattr(factory, '__module__', '?')}:{getattr(factory, '__qualname__', '?')}"


def _expected_type() -> str:
    return f"a built-in kind ({', '.join(KINDS)}) or 'package.module:factory'"


def import_factory(spec: str, where: str, search: Path | None = None) -> Callable:
    """The callable ``package.module:factory``, looked for first in ``search``.

    ``search`` is the study's folder: a module or package there is imported from it (and
    wins over an installed one of the same name), and the folder goes to the *end* of
    ``sys.path``, so that the module's own imports of its neighbours work, and worker
    processes (which inherit ``sys.path``) import it by name, while no file beside a study
    can shadow an installed package: a ``matplotlib.py`` there is never the one imported.

    Raises:
        ConfigError: when the module or the attribute cannot be had.

    """
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(where, f"{spec!r}; expected {_expected_type()}")
    try:
        module = _import_from(module_name, search)
    except Exception as exc:  # an import error of the user's module, whatever it is
        raise ConfigError(where, f"cannot import {module_name!r} ({type(exc).__name__}: "
                                 f"{exc})") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(where, f"{module_name!r} has no callable {attr!r}")
    return factory


def _importable(folder: Path | None) -> None:
    """Put ``folder`` at the end of ``sys.path`` (where it shadows nothing installed)."""
    if folder is not None and str(folder) not in sys.path:
        sys.path.append(str(folder))


def _import_from(name: str, folder: Path | None) -> ModuleType:
    """Import ``name``; its top-level package or module from ``folder`` when it is there."""
    top = name.partition(".")[0]
    _importable(folder)
    if folder is not None and top not in sys.modules:
        found = importlib.machinery.PathFinder.find_spec(top, [str(folder)])
        if found is not None and found.loader is not None:
            module = importlib.util.module_from_spec(found)
            sys.modules[top] = module
            try:
                found.loader.exec_module(module)
            except BaseException:
                sys.modules.pop(top, None)
                raise
    return importlib.import_module(name)


# --- a study's controllers ------------------------------------------------------------------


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
        return () if declaration is None else tunable(declaration)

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


class _NotImported:
    """A user's factory that was not imported; calling it says why and how to allow it."""

    parameters = None

    def __init__(self, kind: str, where: str) -> None:
        self.kind, self.where = kind, where
        self.__module__, _, self.__qualname__ = kind.partition(":")

    def __call__(self, *args: object, **kwargs: object) -> Controller:
        raise ConfigError(f"{self.where}.type",
                          f"{self.kind!r} is a user's module, and a study read from a results "
                          "folder imports none unless asked (delta-pin animate --trust-code, "
                          "if you trust the folder's code)")


def spec_from_table(label: str, table: Mapping[str, object], search: Path | None = None,
                    import_code: bool = True) -> ControllerSpec:
    """Check a ``[controllers.<label>]`` table (its ``type`` and parameters).

    With ``import_code`` False a user's ``package.module:factory`` is not imported: building
    that controller raises :class:`ConfigError` (a study read from a results folder someone
    sent runs no code of theirs unasked; its built-in controllers still run).
    """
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
        raise ConfigError(f"{where}.type", f"{kind!r}; expected {_expected_type()}")
    elif kind in KINDS:
        check_parameters(KINDS[kind].parameters, rest, where)
        return ControllerSpec(label, kind, tuple(rest.items()), None, tuned)
    elif not import_code:  # parsed, never imported: only building it says why not
        return ControllerSpec(label, kind, tuple(rest.items()), _NotImported(kind, where),
                              tuned)
    else:
        factory = import_factory(kind, f"{where}.type", search)
    declaration = getattr(factory, "parameters", None)
    if declaration is not None:
        check_parameters(declaration, rest, where)
    return ControllerSpec(label, kind, tuple(rest.items()), factory, tuned)
