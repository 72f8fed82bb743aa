"""Disturbance estimators (one contract), the paper's observer and the adaptive gain."""

from .adaptive_gain import AdaptiveGain
from .base import Estimator, check_estimator, diagonal_inertia
from .estimators import (
    ESTIMATORS,
    EstimatorTuning,
    FilteredSuperTwisting,
    LevantDifferentiatorObserver,
    LinearESO,
    TimeDelayEstimator,
)
from .super_twisting import ObserverGains, SuperTwistingObserver

__all__ = ["ESTIMATORS", "AdaptiveGain", "Estimator", "EstimatorTuning", "FilteredSuperTwisting",
           "LevantDifferentiatorObserver", "LinearESO", "ObserverGains", "SuperTwistingObserver",
           "TimeDelayEstimator", "check_estimator", "diagonal_inertia"]
