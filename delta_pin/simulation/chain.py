"""The sensor and actuator chain a real robot puts between the plant and the controller.

Sensor side, at each sample t_k:

1. the encoder quantises the true angle to a whole multiple of q = 2 pi / counts
   (``encoder_counts``), rounding to the nearest count;
2. the noise of the sample is added (the paper's Gaussian noise, Section 6);
3. the controller receives the measurement taken ``measurement_delay`` samples earlier
   (before the run the robot rests at its initial angles, measured like any other).

Actuator side, over each period [t_k, t_k+1):

1. the command is clipped to the motors' limit (``torque_limit``), and the samples where a
   command exceeded it are counted;
2. the applied torque follows the clipped command u_k through a first-order lag of
   bandwidth f (``actuator_bandwidth``, a current loop): tau' = 2 pi f (u_k - tau), whose
   solution over the period is tau(t_k + s) = u_k + (tau(t_k) - u_k) exp(-2 pi f s). The
   plant evaluates it at every stage of its step: the lag is integrated exactly, not
   sampled. The applied torque starts at zero.

Each element at its default (None, 0) is ideal, and a run with all four ideal is the run
without a chain, bit for bit: the controller receives theta + noise and the plant the
command. The run logs what the plant received (``tau``, at each sample instant) beside what
the controller asked for (``tau_command``).
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ParameterError

#: The declared ranges of the chain's settings (their units in SimulationSettings).
ENCODER_COUNTS_RANGE = (1, 2**48)
MEASUREMENT_DELAY_RANGE = (0, 1000)
TORQUE_LIMIT_RANGE = (1e-9, 1e6)
ACTUATOR_BANDWIDTH_RANGE = (0.1, 1e5)


def _whole(name: str, value: object, lo: int, hi: int) -> int:
    """``value`` as an integer in [lo, hi]; an integral float is taken, anything else not."""
    number = value
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        number = int(value)
    if isinstance(number, bool) or not isinstance(number, int | np.integer) or not (
            lo <= number <= hi):
        raise ParameterError(name, value, f"a whole number from {lo} to {hi}")
    return int(number)


def _positive(name: str, value: object, lo: float, hi: float, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating) or not (
            math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(name, value, f"a number from {lo:g} to {hi:g} {unit}")
    return float(value)


def check_chain(settings: object) -> None:
    """Check (and normalise to int, float or a tuple) the four chain settings.

    Raises:
        ParameterError: naming the setting, the value and the range it takes.

    """
    counts = settings.encoder_counts
    if counts is not None:
        object.__setattr__(settings, "encoder_counts",
                           _whole("encoder_counts", counts, *ENCODER_COUNTS_RANGE))
    object.__setattr__(settings, "measurement_delay",
                       _whole("measurement_delay", settings.measurement_delay,
                              *MEASUREMENT_DELAY_RANGE))
    limit = settings.torque_limit
    if limit is not None:
        if isinstance(limit, list | tuple | np.ndarray):
            if len(limit) == 0:
                raise ParameterError("torque_limit", limit, "one limit, or one per joint [N m]")
            limit = tuple(_positive("torque_limit", x, *TORQUE_LIMIT_RANGE, "N m") for x in limit)
        else:
            limit = _positive("torque_limit", limit, *TORQUE_LIMIT_RANGE, "N m")
        object.__setattr__(settings, "torque_limit", limit)
    bandwidth = settings.actuator_bandwidth
    if bandwidth is not None:
        object.__setattr__(settings, "actuator_bandwidth",
                           _positive("actuator_bandwidth", bandwidth,
                                     *ACTUATOR_BANDWIDTH_RANGE, "Hz"))


def chain_is_ideal(settings: object) -> bool:
    """True when every element of the chain is at its ideal default."""
    return (settings.encoder_counts is None and settings.measurement_delay == 0
            and settings.torque_limit is None and settings.actuator_bandwidth is None)


class Sensor:
    """The angle the controller receives at each sample, and what it received, logged.

    Args:
        settings: the run's settings (``encoder_counts``, ``measurement_delay``).
        noise: the run's noise, one row a sample (samples, n) [rad], drawn beforehand.

    """

    def __init__(self, settings: object, noise: np.ndarray) -> None:
        self.noise = noise
        counts = settings.encoder_counts
        self.quantum = None if counts is None else 2.0 * math.pi / counts
        self.delay = settings.measurement_delay
        self.ideal = self.quantum is None and self.delay == 0
        self.measured = None if self.ideal else np.full(noise.shape, np.nan)

    def quantise(self, theta: np.ndarray) -> np.ndarray:
        """``theta`` rounded to the nearest whole count [rad] (unchanged when ideal)."""
        if self.quantum is None:
            return theta
        return np.round(theta / self.quantum) * self.quantum

    def measure(self, k: int, theta: np.ndarray) -> np.ndarray:
        """The angle the controller receives at sample ``k``, the true angle being ``theta``."""
        if self.ideal:
            return theta + self.noise[k]
        self.measured[k] = self.quantise(theta) + self.noise[k]
        return self.measured[max(k - self.delay, 0)]

    def received(self, theta: np.ndarray, n: int) -> np.ndarray:
        """What the controller received at the first ``n`` samples, the true angles ``theta``."""
        if self.ideal:
            return theta[:n] + self.noise[:n]
        rows = np.maximum(np.arange(n) - self.delay, 0)
        return self.measured[rows]


class Actuator:
    """From the controller's command to what the plant receives over the period.

    Args:
        settings: the run's settings (``torque_limit``, ``actuator_bandwidth``).
        n_joints: the number of motors.

    Raises:
        ParameterError: for a torque limit per joint of another length.

    """

    def __init__(self, settings: object, n_joints: int) -> None:
        limit = settings.torque_limit
        if isinstance(limit, tuple) and len(limit) != n_joints:
            raise ParameterError("torque_limit", limit, f"one limit or {n_joints} [N m]")
        self.limit = None if limit is None else np.broadcast_to(
            np.asarray(limit, dtype=float), (n_joints,)).copy()
        bandwidth = settings.actuator_bandwidth
        self.rate = 0.0 if bandwidth is None else 2.0 * math.pi * bandwidth
        self.decay = math.exp(-self.rate * settings.sample_period)
        self.ideal = self.limit is None and bandwidth is None
        self.applied = np.zeros(n_joints)  # the applied torque at the period's start
        self.saturated = 0

    def period(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple | None]:
        """The torque at the period's start, the target u, and the lag, for one period.

        The lag is (tau(t_k) - u, rate [1/s]) for the plant's step, or None without one;
        the applied torque at the next sample follows exactly.
        """
        u = command
        if self.limit is not None:
            over = np.abs(command) > self.limit
            if over.any():
                self.saturated += 1
                u = np.clip(command, -self.limit, self.limit)
        if self.rate == 0.0:
            return u, u, None
        start = self.applied
        self.applied = u + (start - u) * self.decay
        return start, u, (start - u, self.rate)


def applied_torque(tau: np.ndarray, lag: tuple | None, t: float) -> np.ndarray:
    """The applied torque a time ``t`` [s] into the period: u + (tau_0 - u) exp(-rate t)."""
    if lag is None:
        return tau
    difference, rate = lag
    return tau + difference * math.exp(-rate * t)
