"""Standard error of a correlated mean: an AR(1) process has the exact answer
``SE = sigma / sqrt(N) sqrt((1 + phi) / (1 - phi))`` and integral time scale
``T = dt (1/2 + phi / (1 - phi))``."""

import numpy as np
import pytest

from grainflow.validation.statistics import batch_means_error, integral_time_scale, \
    mean_with_uncertainty


def _ar1(phi, n, seed=1):
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=n)
    x = np.empty(n)
    x[0] = noise[0] / np.sqrt(1 - phi ** 2)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + noise[i]
    return x


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_ar1_time_scale_and_standard_error(phi):
    n, dt = 200_000, 0.02
    x = _ar1(phi, n)
    sigma = 1.0 / np.sqrt(1 - phi ** 2)
    exact_se = sigma / np.sqrt(n) * np.sqrt((1 + phi) / (1 - phi))
    exact_t = dt * (0.5 + phi / (1 - phi))
    assert integral_time_scale(x, dt) == pytest.approx(exact_t, rel=0.1)
    out = mean_with_uncertainty(x, dt, batches=50)
    assert out["standard_error_from_time_scale"] == pytest.approx(exact_se, rel=0.1)
    # 50 batches: the estimate itself scatters by ~1/sqrt(98) = 10 %
    assert out["standard_error_batch_means"] == pytest.approx(exact_se, rel=0.35)


def test_white_noise_batch_error_is_sigma_over_sqrt_n():
    x = _ar1(0.0, 100_000, seed=4)
    assert batch_means_error(x, 100) == pytest.approx(1 / np.sqrt(x.size), rel=0.2)
    assert np.isnan(batch_means_error(x[:5], 5))
