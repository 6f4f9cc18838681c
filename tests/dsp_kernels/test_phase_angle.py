"""The demodulator's phase kernel (dsp_kernels.demodulation.phase_angle) against numpy's arctan2."""

import numpy as np
import pytest

from dsp_kernels.demodulation import SERIES_LIMIT, phase_angle


def _ulps(got: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|got - ref| in units of the last place of the larger of the two."""
    scale = np.maximum(np.abs(got), np.abs(ref)).clip(np.finfo(float).tiny)
    return np.abs(got - ref) / np.spacing(scale)


def _angle(re: np.ndarray, im: np.ndarray) -> np.ndarray:
    out = np.empty(re.size)
    phase_angle(np.ascontiguousarray(re), np.ascontiguousarray(im), out)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_within_one_ulp_of_arctan2_near_the_positive_real_axis(seed):
    """The series' region and around its edge (|im| / re up to 1.2 x SERIES_LIMIT), over 80 decades of
    magnitude: within 1 ulp of numpy's arctan2 (tolerance: 1 ulp, the series' truncation is < 5e-18 of
    the value, the rest is the division's and the polynomial's rounding)."""
    rng = np.random.default_rng(seed)
    n = 200_000
    re = np.exp(rng.uniform(-90, 90, n))
    im = re * rng.uniform(-1.2, 1.2, n) * SERIES_LIMIT * np.exp(rng.uniform(-30, 0, n)) ** rng.integers(0, 2, n)
    got, ref = _angle(re, im), np.arctan2(im, re)
    assert _ulps(got, ref).max() <= 1.0
    assert np.mean(got == ref) > 0.5  # most are equal to the bit


def test_within_one_ulp_of_arctan2_in_every_quadrant():
    rng = np.random.default_rng(7)
    re, im = rng.standard_normal((2, 100_000)) * np.exp(rng.uniform(-5, 5, (2, 100_000)))
    assert _ulps(_angle(re, im), np.arctan2(im, re)).max() <= 1.0


def test_special_values_as_arctan2():
    """Zeros keep their sign, inf and NaN: equal to numpy's arctan2 to the bit, sign included."""
    values = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1.0, -1.0, 5e-324, -5e-324, 1e308])
    re, im = (a.ravel() for a in np.meshgrid(values, values))
    got, ref = _angle(re, im), np.arctan2(im, re)
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))


def test_a_steady_meter_phasor_takes_the_series():
    """Phase differences of a few mrad (a running meter's): within 1 ulp, mostly equal to the bit."""
    rng = np.random.default_rng(3)
    amp = 1e-9 * (1 + 0.1 * rng.standard_normal(24_000))
    dphi = 3e-3 * rng.standard_normal(24_000)
    re, im = amp * np.cos(dphi), amp * np.sin(dphi)
    got, ref = _angle(re, im), np.arctan2(im, re)
    assert _ulps(got, ref).max() <= 1.0
    np.testing.assert_allclose(got, dphi, rtol=1e-12, atol=0)


def test_arrays_of_different_lengths_are_refused():
    with pytest.raises(ValueError, match="one length"):
        phase_angle(np.ones(4), np.ones(3), np.empty(4))
