"""Statistical uncertainty of time averages of correlated signals (validation layer).

A time series x_1..x_N sampled every dt with an integral time scale T has a mean whose
standard error is ``sigma sqrt(2 T / (N dt))`` (for T >> dt), not ``sigma / sqrt(N)``.
Two estimates:

* :func:`integral_time_scale`: ``T = dt (1/2 + sum_{k>=1} rho_k)`` summed up to the first
  zero crossing of the sample autocorrelation rho_k (the usual truncation);
* :func:`batch_means_error`: split the series into B equal consecutive batches, the
  standard error is ``std(batch means, ddof=1) / sqrt(B)``; valid when a batch is much
  longer than T (with few batches it is itself uncertain: relative error ~ 1/sqrt(2(B-1))).

:func:`mean_with_uncertainty` reports both with the number of independent samples
``N dt / (2 T)``.
"""

from __future__ import annotations

import math

import numpy as np


def integral_time_scale(values, dt):
    """Integral time scale T [s] of ``values`` sampled every ``dt`` [s] (module docstring);
    NaN for fewer than 4 samples or a constant signal."""
    x = np.asarray(values, dtype=float)
    x = x - x.mean()
    n = x.size
    var = float(np.dot(x, x)) / n if n else 0.0
    if n < 4 or var == 0.0:
        return math.nan
    spectrum = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:n] / (var * np.arange(n, 0, -1))
    crossing = np.flatnonzero(acf <= 0.0)
    last = int(crossing[0]) if crossing.size else n
    return float(dt * (0.5 + np.sum(acf[1:last])))


def batch_means_error(values, batches=5):
    """Standard error of the mean by ``batches`` consecutive batch means (module
    docstring); NaN when there are fewer samples than 2 per batch."""
    x = np.asarray(values, dtype=float)
    size = x.size // int(batches)
    if batches < 2 or size < 2:
        return math.nan
    means = x[:size * batches].reshape(batches, size).mean(axis=1)
    return float(np.std(means, ddof=1) / math.sqrt(batches))


def mean_with_uncertainty(values, dt, batches=5):
    """Dict of the mean, the standard deviation, the integral time scale [s], the number of
    independent samples and the standard error of the mean by both estimates."""
    x = np.asarray(values, dtype=float)
    scale = integral_time_scale(x, dt)
    independent = x.size * dt / (2.0 * scale) if scale and scale > 0 else math.nan
    sigma = float(np.std(x)) if x.size else math.nan
    return {"mean": float(np.mean(x)) if x.size else math.nan, "std": sigma,
            "integral_time_scale_s": scale, "independent_samples": independent,
            "standard_error_from_time_scale": sigma / math.sqrt(independent)
            if independent and independent > 0 else math.nan,
            "standard_error_batch_means": batch_means_error(x, batches),
            "batches": int(batches)}
