"""The RMS random error and record length against closed forms and a Monte-Carlo of filtered noise."""

import numpy as np
import pytest
from scipy import signal

from estimator.rms_uncertainty import record_length_for_rms_s, rms_relative_uncertainty, statistical_bandwidth_hz


def test_statistical_bandwidth_closed_forms():
    f = np.linspace(0.0, 2000.0, 2_000_001)
    # Ideal band: B_s = its width.
    assert statistical_bandwidth_hz(f, ((f >= 10) & (f <= 30)).astype(float)) == pytest.approx(20.0, rel=1e-3)
    # First-order low-pass G = 1 / (1 + (f/fc)^2): int G = fc pi/2 (to infinity), int G^2 = fc pi/4, so
    # B_s = pi fc (to 2000 Hz = 400 fc the tails cost ~0.3 %).
    fc = 5.0
    assert statistical_bandwidth_hz(f, 1 / (1 + (f / fc) ** 2)) == pytest.approx(np.pi * fc, rel=5e-3)


def test_record_length_inverts_the_uncertainty():
    t = record_length_for_rms_s(0.015, 6.0)
    assert rms_relative_uncertainty(6.0, t) == pytest.approx(0.015, rel=1e-12)


def test_monte_carlo_rms_scatter_matches_the_formula():
    # White noise through a 4th-order 8 Hz Butterworth (not the meter's filter), records of 12 s at
    # 400 Hz: the scatter of the RMS over 600 records agrees with 1 / (2 sqrt(B_s T)) to 10 % (the
    # scatter's own sampling error is ~3 %).
    fs, T, n_rec = 400.0, 12.0, 600
    sos = signal.butter(4, 8.0, fs=fs, output="sos")
    f, h = signal.sosfreqz(sos, worN=1 << 16, fs=fs)
    b_s = statistical_bandwidth_hz(f, np.abs(h) ** 2)
    rng = np.random.default_rng(7)
    settle = 200
    x = signal.sosfilt(sos, rng.standard_normal((n_rec, int(T * fs) + settle)), axis=-1)[:, settle:]
    rms = np.sqrt(np.mean(x**2, axis=-1))
    assert np.std(rms) / np.mean(rms) == pytest.approx(rms_relative_uncertainty(b_s, T), rel=0.10)


@pytest.mark.parametrize("bad", [(np.array([0.0, 1.0]), np.array([1.0, -1.0])),
                                 (np.array([0.0, 1.0]), np.array([0.0, 0.0])),
                                 (np.array([1.0, 0.0]), np.array([1.0, 1.0])),
                                 (np.array([0.0, 1.0]), np.array([np.nan, 1.0]))])
def test_bad_spectra_are_refused(bad):
    with pytest.raises(ValueError):
        statistical_bandwidth_hz(*bad)
