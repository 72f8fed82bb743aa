"""The contract of a disturbance estimator: what a compensated PD calls, and when.

An estimator knows the diagonal inertia I and the measured angles, and estimates zeta in
I theta_ddot = tau + zeta (Eq. (3)). A run calls, in this order:

1. :meth:`Estimator.reset` once, with the run's sample period T: every state and every
   quantity that depends on T (a discretisation, a filter constant) is made anew here, so
   an estimator reused for runs of different periods behaves as a fresh one;
2. at each sample, :meth:`Estimator.estimate` with the angles measured at this sample
   (the torque is not known yet), then :meth:`Estimator.propagate` with the torque the
   controller applied.

:func:`check_estimator` tells, in one line, what an object lacks to be one.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import asdict, is_dataclass

import numpy as np

from ..exceptions import ParameterError


def diagonal_inertia(known_inertia) -> np.ndarray:
    """The known I as one value per joint [kg m^2].

    From an (n, n) diagonal matrix, n values, or a scalar for three equal joints.

    Raises:
        ParameterError: for a matrix that is not diagonal, or a value that is not positive.

    """
    inertia = np.asarray(known_inertia, dtype=float)
    if inertia.ndim == 2:
        if inertia.shape[0] != inertia.shape[1] or np.any(inertia != np.diag(np.diag(inertia))):
            raise ParameterError("known_inertia", inertia.tolist(), "a diagonal matrix")
        inertia = np.diag(inertia)
    elif inertia.ndim == 0:
        inertia = np.full(3, float(inertia))
    if inertia.ndim != 1 or not np.all(np.isfinite(inertia) & (inertia > 0)):
        raise ParameterError("known_inertia", inertia.tolist(),
                             "positive inertias: a scalar, one per joint, or a diagonal matrix")
    return inertia.copy()


#: What a run calls on an estimator (see the module docstring).
ESTIMATOR_METHODS = ("reset", "estimate", "propagate")


class Estimator(ABC):
    """A sampled estimator of zeta from the measured angles and the applied torque.

    Subclasses set ``name`` (its name in records), may set ``parameters`` (the frozen
    dataclass of its tuning, declared with :func:`delta_pin.declarations.param`) and
    ``summary`` (one line for the documentation's tables), and implement the three methods.

    Args:
        known_inertia: I, (n, n) diagonal, n values or a scalar [kg m^2].

    """

    name: str = "estimator"
    parameters: type | None = None
    summary: str = ""

    def __init__(self, known_inertia: np.ndarray) -> None:
        self.inertia = diagonal_inertia(known_inertia)
        self.sample_period = math.nan  # set by reset()

    def start(self, sample_period: float) -> None:
        """Check and keep the run's sample period T [s] (the first step of every reset)."""
        if not (isinstance(sample_period, int | float) and math.isfinite(sample_period)
                and sample_period > 0):
            raise ParameterError("sample_period", sample_period, "a positive period in s")
        self.sample_period = float(sample_period)

    @abstractmethod
    def reset(self, sample_period: float) -> None:
        """Start a run sampled every ``sample_period`` [s]: every state made anew."""

    @abstractmethod
    def estimate(self, theta: np.ndarray) -> np.ndarray:
        """zeta_hat (n,) [N m] from the angles ``theta`` [rad] measured at this sample."""

    @abstractmethod
    def propagate(self, tau: np.ndarray) -> None:
        """Advance one sample with the applied torque ``tau`` (n,) [N m]."""

    def observed_state(self) -> dict[str, np.ndarray]:
        """The state estimates to log before this sample's update (``x1_hat``, ``x2_hat``).

        By default those of the two attributes the estimator has and has set; a run logs
        them beside zeta_hat.
        """
        out = {}
        for key in ("x1_hat", "x2_hat"):
            value = getattr(self, key, None)
            if value is not None:
                out[key] = np.array(value, dtype=float)
        return out

    def native_parameters(self) -> dict[str, object] | None:
        """The fields of its C form (``dp_params``: the kind and its own), or None.

        As :meth:`delta_pin.controllers.Controller.native_parameters`: only the class whose
        body the C form mirrors has one, not a subclass of it.
        """
        return None

    def describe(self) -> dict[str, object]:
        """The estimator's configuration, for records."""
        info: dict[str, object] = {"name": self.name}
        for attr in ("gains", "tuning"):
            value = getattr(self, attr, None)
            if is_dataclass(value):
                info[attr] = asdict(value)
        return info


def check_estimator(estimator: object, where: str = "estimator") -> None:
    """Refuse an object that is not an :class:`Estimator`, naming what it lacks.

    Raises:
        ParameterError: for an object without the methods a run calls, or one whose
            ``reset`` takes no sample period.

    """
    if isinstance(estimator, Estimator):
        return
    missing = [m for m in ESTIMATOR_METHODS if not callable(getattr(estimator, m, None))]
    raise ParameterError(where, type(estimator).__name__,
                         "a delta_pin.observers.Estimator (reset(sample_period), "
                         "estimate(theta), propagate(tau))"
                         + (f"; it lacks {', '.join(missing)}" if missing else ""))
