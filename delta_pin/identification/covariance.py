"""Least-squares covariance when the residual is autocorrelated (Newey and West, 1987).

The textbook covariance of a least-squares fit, sigma^2 (A^T A)^-1, holds for residuals
that are independent from sample to sample. A filtered, decimated log's residuals are not:
the parallel filter spreads each disturbance over several kept samples, and model errors
(friction turning over, a flexible joint) last longer still. The fit's own standard
deviation then comes out a fraction of the seed-to-seed spread. The heteroscedasticity-
and-autocorrelation-consistent ("sandwich") estimate is

    cov = (A^T A)^-1  S  (A^T A)^-1,   S = G_0 + sum_{l=1..L} (1 - l/(L+1)) (G_l + G_l^T),

with g_k = A_k^T e_k the score of sample k (its three joint rows together) and
G_l = sum_k g_k g_{k-l}^T; the Bartlett weights keep S positive semidefinite.

The lag ``L`` is read from the residual itself: the first lag at which its
autocorrelation (averaged over the joints) falls inside the white-noise band
2/sqrt(n), doubled, and never below Newey and West's rule floor(4 (n/100)^(2/9)).
"""

from __future__ import annotations

import numpy as np


def residual_lags(residual: np.ndarray) -> int:
    """The Bartlett window's length L for a residual of shape (n, joints)."""
    e = np.asarray(residual, dtype=float)
    n = len(e)
    rule = int(4.0 * (n / 100.0) ** (2.0 / 9.0))
    e = e - e.mean(axis=0)
    var = np.sum(e**2, axis=0)
    if n < 4 or not np.all(var > 0):
        return max(rule, 0)
    band = 2.0 / np.sqrt(n)
    for lag in range(1, n // 4):
        rho = np.mean(np.sum(e[lag:] * e[:-lag], axis=0) / var)
        if abs(rho) < band:
            return max(2 * (lag - 1), rule)
    return max(n // 4, rule)


def hac_covariance(a: np.ndarray, residual: np.ndarray, rows_per_sample: int = 3,
                   lags: int | None = None, instruments: np.ndarray | None = None
                   ) -> tuple[np.ndarray, int]:
    """The sandwich covariance of ``x`` in ``a x = y`` and the lag used.

    ``a`` is (n * rows_per_sample, p) with each sample's rows together, ``residual`` the
    fit's y - a x of length n * rows_per_sample. With ``lags`` 0 it is White's
    heteroscedasticity-consistent estimate. With ``instruments`` Z (the shape of ``a``)
    it is the instrumental-variable estimate's, (Z^T A)^-1 S (A^T Z)^-1 with the scores
    Z_k^T e_k.
    """
    a = np.asarray(a, dtype=float)
    e = np.asarray(residual, dtype=float)
    z = a if instruments is None else np.asarray(instruments, dtype=float)
    p = a.shape[1]
    n = len(e) // rows_per_sample
    scores = np.einsum("kjp,kj->kp", z.reshape(n, rows_per_sample, p),
                       e.reshape(n, rows_per_sample))
    if lags is None:
        lags = residual_lags(e.reshape(n, rows_per_sample))
    s = scores.T @ scores
    for lag in range(1, lags + 1):
        g = scores[lag:].T @ scores[:-lag]
        s += (1.0 - lag / (lags + 1.0)) * (g + g.T)
    bread = np.linalg.pinv(z.T @ a)
    cov = bread @ s @ bread.T
    return 0.5 * (cov + cov.T), lags
