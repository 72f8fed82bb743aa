"""Each built-in estimator as a controller kind: the compensated PD with that estimator.

Its parameters are the PD's, the compensation's and the estimator's own tuning
(:class:`~delta_pin.observers.EstimatorTuning`, declared beside the estimators); its name,
description and tunable parameters come from the estimator class (:data:`ESTIMATORS`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..declarations import declared
from ..observers.adaptive_gain import AdaptiveGain
from ..observers.base import Estimator
from ..observers.estimators import ESTIMATORS, EstimatorTuning
from .base import Controller
from .compensated import CompensatedPD, CompensationParameters
from .context import ControllerContext
from .registry import ControllerKind, register_kind


@dataclass(frozen=True)
class EstimatorParameters(CompensationParameters):
    """A practitioner's estimator behind the same PD, knowing only I and theta."""

    adaptive: bool = declared(AdaptiveGain, "enabled", default=False)
    bandwidth: float = declared(EstimatorTuning, "bandwidth")
    rho: float = declared(EstimatorTuning, "rho")

    def tuning(self) -> EstimatorTuning:
        """The estimator's tuning."""
        return EstimatorTuning(bandwidth=self.bandwidth, rho=self.rho)


def _estimator_kind(estimator: type[Estimator]) -> ControllerKind:
    def build(context: ControllerContext, p: EstimatorParameters) -> Controller:
        return CompensatedPD(estimator(context.known_inertia, p.tuning()), pd=p,
                             adaptive=p.adaptive_gain(), compensation_sign=p.compensation_sign,
                             name=estimator.name)

    return ControllerKind(estimator.name, f"PD + {estimator.summary}", EstimatorParameters,
                          build, ("kp", "kd", *estimator.tunable))


for _estimator in ESTIMATORS.values():
    register_kind(_estimator_kind(_estimator))
