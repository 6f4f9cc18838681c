"""1/6-octave bands on a line grid and their dB errors."""

import numpy as np
import pytest

from vibration_control.bands import Bands


def test_sixth_octave_bands_cover_the_lines_with_base_two_edges():
    f = np.arange(1, 1101) * 0.5
    b = Bands.on_lines(f, 5.0, 500.0)
    inner = slice(1, -1)  # the end bands are clipped to the range
    np.testing.assert_allclose(b.high_hz[inner] / b.low_hz[inner], 2 ** (1 / 6), rtol=1e-12)
    np.testing.assert_allclose(b.low_hz[1:], b.high_hz[:-1], rtol=1e-12)
    inside = (f >= 5.0) & (f <= 500.0)
    assert np.all(b.index[inside] >= 0) and np.all(b.index[~inside] == -1)
    for k in np.flatnonzero(inside):
        assert b.low_hz[b.index[k]] * (1 - 1e-12) <= f[k] <= b.high_hz[b.index[k]] * (1 + 1e-12)


def test_band_error_is_the_ratio_of_band_sums():
    f = np.arange(1, 1101) * 0.5
    b = Bands.on_lines(f, 5.0, 500.0)
    target = np.vstack([np.ones(f.size), np.ones(f.size)])
    measured = target.copy()
    measured[1] *= 2.0
    err = b.error_db(measured, target)
    assert err.shape == (2, b.n_bands)
    np.testing.assert_allclose(err[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(err[1], 10 * np.log10(2.0), rtol=1e-12)
    target[0, f < 100] = 0.0
    assert np.isnan(b.error_db(measured, target)[0, 0])


def test_band_label():
    b = Bands.on_lines(np.arange(50, 60) * 0.5, 25.0, 30.0)
    assert b.label(0) == f"{b.low_hz[0]:.3g}-{b.high_hz[0]:.3g} Hz"
    assert b.low_hz[0] == pytest.approx(25.0)
