"""periodic_copy against numpy's fancy indexing (the closed form it replaces), bit for bit."""

import numpy as np
import pytest

from vibration_control.periodic import periodic_copy


@pytest.mark.parametrize("seed", range(8))
def test_equals_modulo_indexing(seed):
    rng = np.random.default_rng(seed)
    n_period = int(rng.integers(1, 50))
    period = rng.standard_normal((int(rng.integers(1, 7)), n_period))
    start, n = int(rng.integers(0, 10 * n_period)), int(rng.integers(0, 5 * n_period))
    out = np.full((period.shape[0], n), np.nan)
    periodic_copy(period, start, out)
    np.testing.assert_array_equal(out, period[:, np.arange(start, start + n) % n_period])
