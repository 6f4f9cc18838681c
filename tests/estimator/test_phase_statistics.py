"""Delta-phi statistics: streaming mean/RMS deviation for any block split, a line's amplitude from a PSD."""

import numpy as np
import pytest
from scipy import signal

from estimator.phase_statistics import BatchedVariance, StreamingMoments, line_amplitude
from estimator.rms_uncertainty import rms_relative_uncertainty, statistical_bandwidth_hz
from estimator.welch import WelchEstimator, WelchParams

FS = 24000.0


def _split(x, rng):
    cuts = np.sort(rng.integers(0, x.size, size=rng.integers(1, 40)))
    return np.split(x, cuts)


@pytest.mark.parametrize("seed", range(5))
def test_streaming_moments_equal_numpy_for_any_split(seed):
    rng = np.random.default_rng(seed)
    x = 2e-3 + 1e-4 * rng.standard_normal(100000)  # Delta-phi-like: mean >> spread
    for _ in range(3):
        m = StreamingMoments()
        for part in _split(x, rng):
            m.update(part)
        assert m.n == x.size
        assert m.mean == pytest.approx(x.mean(), rel=1e-12, abs=0)
        assert m.std == pytest.approx(x.std(), rel=1e-10, abs=0)


def test_streaming_moments_large_offset_keeps_digits():
    x = 1e3 + np.array([1.0, -1.0, 2.0, -2.0]) * 1e-6
    m = StreamingMoments()
    m.update(x[:1])
    m.update(x[1:])
    assert m.std == pytest.approx(np.sqrt(2.5) * 1e-6, rel=1e-9)


def test_streaming_moments_empty_is_nan():
    m = StreamingMoments()
    m.update(np.array([]))
    assert m.n == 0 and np.isnan(m.mean) and np.isnan(m.std)
    m.update(np.array([3.0]))
    assert m.mean == 3.0 and m.std == 0.0


def test_line_amplitude_of_a_sinusoid():
    amplitude, f0 = 5e-6, 87.3
    t = np.arange(int(10 * FS)) / FS
    rng = np.random.default_rng(1)
    y = amplitude * np.sin(2 * np.pi * f0 * t + 0.3) + 1e-9 * rng.standard_normal(t.size)
    params = WelchParams(segment_length=24000, overlap_fraction=0.5, nfft=32768, window="hann_symmetric")
    est = WelchEstimator(params, FS, ("y_act",))
    est.process(y[None])
    assert line_amplitude(est.result(), "y_act", f0) == pytest.approx(amplitude, rel=2e-3)


def test_batched_variance_is_block_size_invariant_and_matches_the_scatter_formula():
    # Filtered white noise (4th-order 6 Hz Butterworth at 300 Hz, not the meter's), 40 batches of 15 s,
    # decimated by 3 (indices every 3rd sample): eps from the batches agrees with Bendat and Piersol's
    # 1 / (2 sqrt(B_s T)) to 30 % (its own sampling error with 40 batches is ~11 %), and is the same
    # whatever the block split.
    fs, batch_s, n_batch, origin = 300.0, 15.0, 40, 1000
    sos = signal.butter(4, 6.0, fs=fs, output="sos")
    n = origin + int(batch_s * fs) * n_batch
    x = 1e-4 * signal.sosfilt(sos, np.random.default_rng(3).standard_normal(n)) + 2e-3
    idx = np.arange(origin, n, 3)
    results = []
    for block in (7, 1000, idx.size):
        bv = BatchedVariance(int(batch_s * fs), origin)
        for k in range(0, idx.size, block):
            bv.update(idx[k:k + block], x[idx[k:k + block]])
        results.append(bv.rms_relative_uncertainty)
        assert bv.batch_variances().size == n_batch
    assert results[0] == pytest.approx(results[2], rel=1e-9) and results[1] == pytest.approx(results[2], rel=1e-9)
    f, h = signal.sosfreqz(sos, worN=1 << 15, fs=fs)
    expected = rms_relative_uncertainty(statistical_bandwidth_hz(f, np.abs(h) ** 2), batch_s * n_batch)
    assert results[0] == pytest.approx(expected, rel=0.30)


def test_batched_variance_needs_two_complete_batches():
    bv = BatchedVariance(100)
    bv.update(np.arange(150), np.random.default_rng(0).standard_normal(150))
    assert np.isnan(bv.rms_relative_uncertainty)  # one complete batch and a partial one
    assert bv.batch_variances().size == 1
