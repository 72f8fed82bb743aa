"""A smoothing differentiator for logs without rates: centred Savitzky-Golay filters.

Each sample's derivative is that of the least-squares polynomial of degree ``order`` fitted
to the ``window`` samples centred on it (at the ends, to the first or last window). The
filter is centred, so it has no delay; its bandwidth is the frequency at which its gain
falls 3 dB below that of the ideal derivative, computed from its coefficients
(:func:`bandwidth_hz`). Savitzky and Golay, Anal. Chem. 36(8), 1964.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError

# The bandwidth search's log grid: from this fraction of 1 / (window dt), in this many points.
_GRID_START, _GRID_POINTS = 0.01, 2000


@dataclass(frozen=True)
class SavitzkyGolay:
    """Centred polynomial smoothing differentiator.

    Attributes:
        window: odd number of samples in each fit.
        order: degree of the fitted polynomial (>= the highest derivative asked for).

    """

    window: int = 31
    order: int = 3

    def __post_init__(self) -> None:
        if not (isinstance(self.window, int) and self.window >= 3 and self.window % 2 == 1):
            raise ParameterError("window", self.window, "an odd number of samples >= 3")
        if not (isinstance(self.order, int) and 2 <= self.order < self.window):
            raise ParameterError("order", self.order, "a degree from 2 to window - 1")

    def derivative(self, x: np.ndarray, dt: float, n: int) -> np.ndarray:
        """The ``n``-th derivative of the columns of ``x`` sampled every ``dt`` [s].

        scipy.signal.savgol_filter, centred; in the first and last half-windows the end
        windows' polynomials are evaluated (its default ``mode``, "interp").
        """
        x = np.asarray(x, dtype=float)
        if x.shape[0] < self.window:
            raise ParameterError("samples", x.shape[0], f"at least window = {self.window}")
        import scipy.signal  # here, not at import: scipy costs 40 MB and a second a process

        return scipy.signal.savgol_filter(x, self.window, self.order, deriv=n, delta=dt, axis=0)

    def matched_kernel(self, n: int) -> np.ndarray:
        """The smoothing kernel the ``n``-th derivative estimate applies.

        derivative(x, dt, n) = kernel * x^(n), up to the difference between sampled and
        continuous derivatives (tested: by summation by parts).

        The filter's coefficients c annihilate polynomials of degree below n, so they are
        the n-th difference of a kernel g of 2 (half - 1) + 1 + ... samples, found by
        summing c n times; g sums to one. Smoothing a signal that the n-th derivative enters
        linearly (a torque, against an acceleration) with g puts both through the same
        filter, at every frequency, not only at the same bandwidth.
        """
        if not (isinstance(n, int) and 0 <= n <= self.order):
            raise ParameterError("n", n, f"a derivative order from 0 to {self.order}")
        import scipy.signal

        # scipy's default order reverses c: c is symmetric or antisymmetric, and the
        # normalisation below takes the sign away, so the order does not matter.
        c = scipy.signal.savgol_coeffs(self.window, self.order, deriv=n)
        g = c
        for _ in range(n):
            g = np.cumsum(g)[:-1]
        return g / np.sum(g)

    def smooth_matched(self, x: np.ndarray, n: int) -> np.ndarray:
        """``x`` (columns along axis 0) smoothed with :meth:`matched_kernel` ``(n)``.

        The first and last half-windows are not meaningful.
        """
        g = self.matched_kernel(n)[::-1]
        return np.apply_along_axis(np.convolve, 0, np.asarray(x), g, mode="same")

    def bandwidth_hz(self, dt: float, n: int) -> float:
        """Frequency [Hz] where the filter's gain is 3 dB below the ideal (i w)^n.

        The first crossing on a log grid of 2000 frequencies from far below the filter's
        cut-off up to Nyquist, refined by Brent's method (to scipy's 2e-12 Hz); Nyquist when
        the gain never falls that far (a high degree in a short window can hold the second
        derivative's gain above it: window 13, degree 12).
        """
        import scipy.optimize
        import scipy.signal

        # Reversed coefficients (scipy's default "conv" order) change the phase only.
        c = scipy.signal.savgol_coeffs(self.window, self.order, deriv=n, delta=dt)
        floor = 10 ** (-3 / 20)
        nyquist = 0.5 / dt

        def excess(f: np.ndarray) -> np.ndarray:
            # |H| does not depend on where the window is centred (that is phase only).
            _, h = scipy.signal.freqz(c, worN=np.atleast_1d(f), fs=1.0 / dt)
            return np.abs(h) / (2 * np.pi * np.atleast_1d(f)) ** n - floor

        # The cut-off is about 1 / (window dt) or above; a hundredth of it, the gain is the
        # ideal's to a few parts in 1e5, so the first grid point is above the floor. The grid
        # only brackets the first crossing, which Brent's method then finds to its tolerance.
        freqs = np.geomspace(nyquist * _GRID_START / self.window, nyquist, _GRID_POINTS)
        below = np.flatnonzero(excess(freqs) < 0)
        if not len(below):
            return nyquist
        return float(scipy.optimize.brentq(lambda f: excess(f)[0], freqs[below[0] - 1],
                                           freqs[below[0]]))

    def describe(self, dt: float) -> dict[str, float]:
        """Window, order, delay and bandwidths for records."""
        return {"method": "centred Savitzky-Golay", "window_samples": self.window,
                "window_s": self.window * dt, "order": self.order, "delay_s": 0.0,
                "bandwidth_rate_hz": self.bandwidth_hz(dt, 1),
                "bandwidth_acceleration_hz": self.bandwidth_hz(dt, 2)}
