"""Plants: what a run advances one control period at a time, and how one is chosen.

A plant meets :class:`Plant` (``advance``: RK4 on the tree with projections, or an
engine's own integrator) and may meet :class:`MultiratePlant` (``advance_multirate``:
the multirate scheme). :func:`make_plant` picks the compiled or the Python plant for a
model; :func:`period_call` binds a plant's period method to a run's settings.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import KernelUnavailable, ParameterError
from ..robot.model import DeltaModel
from ..robot.parameters import FrictionParameters
from ..robot.serial import SerialModel
from .native import NativePlant
from .outcome import PeriodOutcome
from .plant import ClosedChainPlant
from .serial_plant import SerialPlant
from .settings import SCHEME_TABLE, Scheme, SimulationSettings


@runtime_checkable
class Plant(Protocol):
    """A plant: one control period with the torque held, from (q, v) on the closures."""

    def advance(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                substeps: int, refine: int = 1, band: float = 3.0) -> PeriodOutcome: ...


@runtime_checkable
class MultiratePlant(Plant, Protocol):
    """A plant that also runs the multirate scheme (:mod:`delta_pin.simulation.multirate`)."""

    def advance_multirate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, period: float,
                          intervals: int, steps: int, refine: int, band: float,
                          resolution: float, extrapolate: bool) -> PeriodOutcome: ...


def check_plant(plant: object) -> None:
    """Refuse an object that cannot advance a period, in one line.

    Raises:
        ParameterError: for a plant without ``advance``.

    """
    if not callable(getattr(plant, "advance", None)):
        raise ParameterError("plant", type(plant).__name__,
                             "a plant with advance(q, v, tau, period, substeps, refine, band) "
                             "(delta_pin.simulation.plants.Plant)")


def make_plant(model: DeltaModel, friction: FrictionParameters, backend: str = "auto"
               ) -> tuple[object, str]:
    """The plant for ``backend`` and the name of the one used.

    Raises:
        KernelUnavailable: when ``native`` is asked for and cannot be had.

    """
    if isinstance(model, SerialModel):
        if backend == "native":
            raise ParameterError("backend", backend, "auto or python for a serial arm")
        return SerialPlant(model, friction), "python"
    if backend in ("auto", "native"):
        try:
            return NativePlant(model, friction), "native"
        except KernelUnavailable:
            if backend == "native":
                raise
    return ClosedChainPlant(model, friction), "python"


def period_call(plant: object, settings: SimulationSettings
                ) -> tuple[Scheme, Callable, tuple, dict]:
    """How ``plant`` runs one period under ``settings``.

    Returns the scheme (``rk4`` for a plant with only ``advance``, such as MuJoCo's or the
    serial arm's), the bound period method, the step arguments that follow (q, v, tau,
    period) in every call, and the plan a run records.
    """
    scheme = SCHEME_TABLE[settings.scheme]
    if not hasattr(plant, scheme.method):
        scheme = SCHEME_TABLE["rk4"]
    plan = settings.integration(scheme.name)
    if scheme.method == "advance_multirate":
        steps = (plan["substeps"], plan["friction_steps"], plan["friction_refine"],
                 plan["friction_band"], plan["friction_resolution"], scheme.extrapolate)
    else:
        steps = (plan["substeps"], plan["friction_refine"], plan["friction_band"])
    return scheme, getattr(plant, scheme.method), steps, plan
