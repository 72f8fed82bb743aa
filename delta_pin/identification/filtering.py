"""The signal processing of Gautier's IDIM-LS: zero-phase low-pass, parallel filtering, decimation.

Identification from a log needs rates and accelerations the log does not carry. The
field's practice (Gautier, "Dynamic identification of robots with power model", ICRA
1997; Gautier, Janot and Vandanjon, IEEE TCST 2013) is, in order:

1. the angles through a zero-phase low-pass (a Butterworth run forward and backward,
   ``scipy.signal.sosfiltfilt``: no lag), well above the motion's bandwidth, and the rates
   and accelerations by central differences of what comes out;
2. the torques and every column of the regressor built on those states through one more
   zero-phase low-pass, the *parallel* filter, the same for both sides of tau = W pi so
   the equation still holds sample by sample (a linear filter commutes with the
   parameters);
3. decimation of both sides, keeping samples far enough apart that the decimated
   Nyquist frequency is above the parallel filter's cut-off.

The cut-offs follow a stated rule from the log's own bandwidth: the motion's bandwidth
``f_m`` is the frequency below which :data:`MOTION_SHARE` of the (mean-removed) angles'
power lies; the parallel filter cuts at :data:`PARALLEL_FACTOR` x f_m and the angles'
filter at :data:`ANGLE_FACTOR` x that (both below 0.4 of the sampling rate). The rates
come from those angles too, unless the log's encoder noise (:func:`encoder_noise_variance`,
read from its own spectrum) exceeds :data:`NOISY_ENCODER_VARIANCE`: then from angles
filtered at :data:`RATE_FACTOR_NOISY` x the parallel cut-off, the accelerations still
from the angles' filter. A
Savitzky-Golay differentiator of the same noise rejection attenuates accelerations inside
the motion's band, and its smoothing of the torques cannot match that exactly: an
independent check found the payload biased by its window (-5.6%, -3.8%, -0.4% at 15, 31,
61 samples), which is why this is the known-robot fit's filtering
(docs/explanation/identification.md).

A sampled controller holds each torque over the period that follows it; a central
difference at a sample averages the acceleration over the period before and after it.
With ``zero_order_hold`` the torques are moved half a period (the mean of a sample and
the one before), which removes a half-sample lag that alone biased the payload by about
2% on a 20 s excitation. The factors were chosen on two kinds of log (a designed excitation
and a pick-and-place cycle) at three noise levels (the angles' factor by a sweep over 2,
4, 6 and 8: ``benchmarks/identification_payload.py --angle-factors``; the rates' by
``--rate-factors``); the report refits
at other cut-offs to show how much the result depends on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..console import Progress
from ..exceptions import IdentificationError, ParameterError

#: The share of the angles' power below the motion's bandwidth.
MOTION_SHARE = 0.999
#: The parallel (torque and regressor) filter's cut-off over the motion's bandwidth.
PARALLEL_FACTOR = 5.0
#: The angles' filter's cut-off over the parallel filter's. At 2 the excitation's payload
#: came out +0.03% high from the true angles themselves, at 4 that floor is +0.008%; the
#: split of the filter shows the rates carry it, not the accelerations (see
#: NOISY_ENCODER_VARIANCE and docs/explanation/identification.md).
ANGLE_FACTOR = 4.0
#: The rates' cut-off over the parallel one on a noisy encoder (see NOISY_ENCODER_VARIANCE).
RATE_FACTOR_NOISY = 2.0
#: Encoder noise variance [rad^2] above which the rates get a filter of their own at
#: RATE_FACTOR_NOISY. The rates feed the friction and Coriolis columns, which are not
#: linear in them: their content above the parallel band reaches the band there, so
#: cutting it (2 x instead of 4 x) biases the payload (+0.03% noise-free, +0.08% at 1e-8
#: rad^2), while noise passed through them spreads it (at 1e-6 rad^2 the 40 seeds' spread
#: is 2.5 g at 4 x, 1.5 g at 2 x). The measured mean squared errors cross between 1e-8
#: and 1e-6 rad^2 (about 2e-7 by log-log interpolation): the rule switches at their
#: geometric middle (docs/explanation/identification.md).
NOISY_ENCODER_VARIANCE = 1e-7
#: The band, from this fraction of the sampling rate to Nyquist, where a log's angles are
#: taken to hold encoder noise alone (a robot's motion has no power there).
NOISE_BAND_FRACTION = 0.35
#: No cut-off above this fraction of the sampling rate (0.5 is Nyquist).
MAX_CUTOFF_FRACTION = 0.4
#: The decimated Nyquist frequency over the parallel filter's cut-off.
DECIMATED_NYQUIST_FACTOR = 2.5
#: Samples dropped at each end, in periods of the parallel filter's cut-off: filtfilt's
#: start-up transients die out within a few periods of a fourth-order Butterworth.
EDGE_PERIODS = 3.0


#: Samples evaluated between two updates of a progress bar along the log.
PROGRESS_CHUNK = 500


def along_log(indices: np.ndarray, label: str, progress: bool):
    """``indices`` one by one, with a progress bar named ``label``.

    The bar moves every PROGRESS_CHUNK samples (the model evaluated along a log takes
    seconds to a minute).
    """
    with Progress(label, len(indices), progress, unit="sample") as bar:
        for start in range(0, len(indices), PROGRESS_CHUNK):
            chunk = indices[start:start + PROGRESS_CHUNK]
            yield from chunk
            bar.advance(len(chunk))


def motion_bandwidth(theta: np.ndarray, dt: float, share: float = MOTION_SHARE) -> float:
    """The frequency below which ``share`` of the mean-removed angles' power lies [Hz]."""
    x = np.asarray(theta, dtype=float)
    x = x - x.mean(axis=0)
    power = np.sum(np.abs(np.fft.rfft(x, axis=0)) ** 2, axis=1)
    if not np.any(power[1:] > 0):
        raise IdentificationError("the log's angles do not move: nothing to identify from "
                                  "(an excitation: delta-pin excite)")
    cumulative = np.cumsum(power) / np.sum(power)
    freqs = np.fft.rfftfreq(len(x), dt)
    return float(freqs[min(np.searchsorted(cumulative, share), len(freqs) - 1)])


def encoder_noise_variance(theta: np.ndarray, dt: float) -> float:
    """The white noise variance on a log's angles [rad^2], mean over the joints.

    Read from the angles' periodogram (Hann window) above NOISE_BAND_FRACTION of the
    sampling rate, where a robot's motion has no power: white noise of variance s^2 has a
    flat one-sided density 2 s^2 / fs. On the project's logs it reads 1e-8 and 1e-6 rad^2
    within 2%, and below 1e-12 rad^2 on noise-free ones; NaN for a log too short to have
    that band (the rule then reads no noise).
    """
    x = np.asarray(theta, dtype=float)
    x = x - x.mean(axis=0)
    n, fs = len(x), 1.0 / dt
    band = np.fft.rfftfreq(n, dt) >= NOISE_BAND_FRACTION * fs
    if n < 8 or not band.any():  # too short a log to show the band
        return math.nan
    window = np.hanning(n)[:, None]
    density = 2.0 * np.abs(np.fft.rfft(x * window, axis=0)) ** 2 / (fs * np.sum(window ** 2))
    return float(np.mean(density[band]) * fs / 2.0)


@dataclass(frozen=True)
class ParallelFilter:
    """How the log is filtered, by the rule in the module's text unless fixed here.

    Attributes:
        cutoff_hz: the parallel filter's cut-off [Hz]; None: PARALLEL_FACTOR x the motion's
            bandwidth.
        angle_cutoff_hz: the angles' filter's cut-off [Hz]; None: ``angle_factor`` x
            the parallel one (at most MAX_CUTOFF_FRACTION of the sampling rate).
        angle_factor: the rule's angles' cut-off over the parallel one (ANGLE_FACTOR).
        rate_factor: the rates' own cut-off over the parallel one, for rates taken from the
            angles through a filter of their own (at most MAX_CUTOFF_FRACTION of the
            sampling rate; the angles' factor gives the angles' filter). None: the rule,
            the angles' filter unless the log's encoder noise (encoder_noise_variance)
            exceeds NOISY_ENCODER_VARIANCE, then RATE_FACTOR_NOISY.
        order: the Butterworth filters' order (doubled by running forward and backward).
        zero_order_hold: the torques were held over the period after their sample (a
            sampled controller's commands); False for torques sampled as measured.

    """

    cutoff_hz: float | None = None
    angle_cutoff_hz: float | None = None
    angle_factor: float = ANGLE_FACTOR
    rate_factor: float | None = None
    order: int = 4
    zero_order_hold: bool = True

    def __post_init__(self) -> None:
        for name in ("cutoff_hz", "angle_cutoff_hz"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int | float)
                                          and math.isfinite(value) and value > 0):
                raise ParameterError(name, value, "a cut-off frequency > 0 [Hz], or None "
                                                  "for the rule")
        for name, what in (("angle_factor", "the angles'"), ("rate_factor", "the rates'")):
            value = getattr(self, name)
            if name == "rate_factor" and value is None:
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 1):
                raise ParameterError(name, value,
                                     f"a factor >= 1 ({what} cut-off over the parallel one)")
        if not (isinstance(self.order, int) and 1 <= self.order <= 8):
            raise ParameterError("order", self.order, "a Butterworth order from 1 to 8")

    def plan(self, theta: np.ndarray, dt: float) -> FilterPlan:
        """The cut-offs, decimation and dropped ends for a log sampled every ``dt`` [s].

        Raises:
            IdentificationError: a cut-off at or above MAX_CUTOFF_FRACTION of the sampling
                rate (named, with the largest allowed), or a log too short for its filter.

        """
        fs = 1.0 / dt
        highest = MAX_CUTOFF_FRACTION * fs
        band = motion_bandwidth(theta, dt)
        cutoff = self.cutoff_hz if self.cutoff_hz is not None else min(
            PARALLEL_FACTOR * max(band, 1.0 / (len(theta) * dt)), highest)
        angle = self.angle_cutoff_hz if self.angle_cutoff_hz is not None else min(
            self.angle_factor * cutoff, highest)
        noise = encoder_noise_variance(theta, dt)
        factor = self.rate_factor
        if factor is None and noise > NOISY_ENCODER_VARIANCE:
            factor = RATE_FACTOR_NOISY
        rate = angle if factor is None else min(factor * cutoff, highest)
        for name, value in (("cutoff_hz", cutoff), ("angle_cutoff_hz", angle)):
            if value > highest:
                raise ParameterError(name, value, f"a cut-off below {highest:g} Hz "
                                                  f"({MAX_CUTOFF_FRACTION:g} of the log's "
                                                  f"{fs:g} Hz sampling rate)")
        decimation = max(1, int(fs / (2.0 * DECIMATED_NYQUIST_FACTOR * cutoff)))
        edge = int(math.ceil(EDGE_PERIODS * fs / cutoff))
        if len(theta) <= 4 * edge + decimation:
            raise IdentificationError(
                f"the log has {len(theta)} samples; its filter at {cutoff:.3g} Hz drops "
                f"{edge} at each end of each of its two stages, leaving none (a longer log, "
                "or a higher --cutoff)")
        return FilterPlan(fs, band, cutoff, angle, decimation, edge, self.order,
                          self.zero_order_hold, rate, noise)


@dataclass(frozen=True)
class FilterPlan:
    """A :class:`ParallelFilter` fixed for one log (what the report states).

    Attributes:
        fs: sampling rate [Hz].
        motion_hz: the motion's bandwidth (MOTION_SHARE of the angles' power) [Hz].
        cutoff_hz: the parallel filter's cut-off [Hz].
        angle_cutoff_hz: the angles' filter's cut-off [Hz].
        decimation: one sample kept in this many.
        edge: samples dropped at each end of each filtering stage.
        order: Butterworth order.
        zero_order_hold: torques moved half a period (see the module's text).
        rate_cutoff_hz: the cut-off of the angles the rates are differenced from [Hz] (the
            angles' own unless the rule or ParallelFilter.rate_factor sets another);
            None: the angles'.
        noise_variance: the log's encoder noise the rule read (encoder_noise_variance)
            [rad^2]; None where not read.

    """

    fs: float
    motion_hz: float
    cutoff_hz: float
    angle_cutoff_hz: float
    decimation: int
    edge: int
    order: int
    zero_order_hold: bool
    rate_cutoff_hz: float | None = None
    noise_variance: float | None = None

    @property
    def separate_rates(self) -> bool:
        """Whether the rates come through a filter of their own."""
        return self.rate_cutoff_hz is not None and self.rate_cutoff_hz != self.angle_cutoff_hz

    def _sos(self, cutoff: float) -> np.ndarray:
        return scipy.signal.butter(self.order, cutoff, fs=self.fs, output="sos")

    def states(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Filtered angles, their rates and accelerations by central differences.

        With rates of their own (``separate_rates``) the rates are differenced from the
        angles through the rates' filter, the accelerations still from the angles' filter.
        """
        dt = 1.0 / self.fs
        theta_f = scipy.signal.sosfiltfilt(self._sos(self.angle_cutoff_hz), theta, axis=0)
        theta_dot = np.gradient(theta_f, dt, axis=0)
        theta_ddot = np.gradient(theta_dot, dt, axis=0)
        if self.separate_rates:
            theta_dot = np.gradient(scipy.signal.sosfiltfilt(
                self._sos(self.rate_cutoff_hz), theta, axis=0), dt, axis=0)
        return theta_f, theta_dot, theta_ddot

    def aligned_torques(self, tau: np.ndarray) -> np.ndarray:
        """Torques at the samples' instants (half a period back when held; see the text)."""
        tau = np.asarray(tau, dtype=float)
        if not self.zero_order_hold:
            return tau
        return np.vstack([tau[:1], 0.5 * (tau[1:] + tau[:-1])])

    def parallel(self, x: np.ndarray) -> np.ndarray:
        """``x`` (time along axis 0) through the parallel filter."""
        return scipy.signal.sosfiltfilt(self._sos(self.cutoff_hz), x, axis=0)

    def kept(self, n: int) -> np.ndarray:
        """The decimated samples kept of ``n``: both stages' ends dropped."""
        return np.arange(2 * self.edge, n - 2 * self.edge, self.decimation)

    def clear_of_coulomb(self, theta_dot: np.ndarray, gamma5) -> np.ndarray:
        """Samples whose parallel filter's window holds no joint inside its Coulomb band.

        Inside |rate| < 3 / gamma5 the friction torque turns over within milliseconds,
        faster than a filter that rejects the noise can follow.
        """
        inside = np.any(np.abs(theta_dot) * np.asarray(gamma5) < 3.0, axis=1)
        window = int(2 * self.fs / self.cutoff_hz) + 1
        return np.convolve(inside.astype(int), np.ones(window, dtype=int), "same") == 0

    def describe(self) -> str:
        """One line for the report."""
        hold = ("torques moved half a period (held by the controller)"
                if self.zero_order_hold else "torques as sampled")
        rates = (f" (the rates from angles at {self.rate_cutoff_hz:.3g} Hz)"
                 if self.separate_rates else "")
        noise = ("" if self.noise_variance is None
                 else f"; the log's encoder noise read as {self.noise_variance:.2g} rad^2")
        return (f"zero-phase Butterworth (order {self.order}, forward and backward): angles "
                f"at {self.angle_cutoff_hz:.3g} Hz, then central differences{rates}; torques and "
                f"every regressor column at {self.cutoff_hz:.3g} Hz (the motion's bandwidth "
                f"{self.motion_hz:.3g} Hz x {PARALLEL_FACTOR:g} unless fixed); one sample in "
                f"{self.decimation} kept; {2 * self.edge} samples dropped at each end; {hold}"
                f"{noise}")
