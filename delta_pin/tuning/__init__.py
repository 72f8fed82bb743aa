"""Equal-budget tuning of a study's controllers (``delta-pin tune``, on Optuna)."""

from .batch import tune_all
from .objective import OBJECTIVES, PENALTY, evaluate, tuning_seeds
from .outputs import tuned_fragment, write_tuning
from .repeats import RepeatedTuning, tune_repeated
from .tuner import TuningError, TuningResult, search_space, tune

__all__ = ["OBJECTIVES", "PENALTY", "RepeatedTuning", "TuningError", "TuningResult",
           "evaluate", "search_space", "tune", "tune_all", "tune_repeated", "tuned_fragment",
           "tuning_seeds", "write_tuning"]
