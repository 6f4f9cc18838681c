"""Resonance identification: synthetic FRFs, the expected Welch estimate, and an end-to-end time series."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import fft, signal

from bench.config import build, load_config
from estimator.identification import (
    IdentificationParams,
    WindowLeakage,
    find_peaks,
    fit_mode,
    identify_from_spectrum,
    identify_modes,
)
from estimator.welch import WelchEstimator, WelchParams
from meter.paper_data import TABLE1_EXPERIMENT_HZ

ZETA = 0.002  # the bench's modal damping (model.paper.damping_ratio): 0.16 Hz half-power band at 40 Hz


@pytest.fixture(scope="module")
def params() -> IdentificationParams:
    return IdentificationParams()


@pytest.fixture(scope="module")
def welch() -> WelchParams:
    return build(WelchParams, load_config()["estimator"]["welch"], "estimator.welch")


def zoh_mode(f_n_hz: float, zeta: float, gain: float, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact (zero-order-hold) discretisation of gain w^2 / (s^2 + 2 zeta w s + w^2)."""
    w = 2 * np.pi * f_n_hz
    b, a, _ = signal.cont2discrete(([gain * w * w], [1.0, 2 * zeta * w, w * w]), 1.0 / fs_hz, method="zoh")
    return b.ravel(), a


def window_autocorrelation(segment: int) -> np.ndarray:
    """r_w[m] = sum_n w[n] w[n + m], m = 0 .. L-1, of the symmetric Hann window."""
    w = signal.windows.hann(segment, sym=True)
    return signal.fftconvolve(w, w[::-1])[segment - 1:]


def expected_welch_h1(modes, fs_hz: float, segment: int, nfft: int) -> tuple[np.ndarray, np.ndarray]:
    """E[H1] for white input: the DFT of the impulse response tapered by the window's autocorrelation."""
    r = window_autocorrelation(segment)
    impulse = np.zeros(segment)
    impulse[0] = 1.0
    h = sum(signal.lfilter(*zoh_mode(f, z, g, fs_hz), impulse) for f, z, g in modes)
    return fft.rfftfreq(nfft, 1.0 / fs_hz), fft.rfft(h * r / r[0], n=nfft)


def modal_frf(f_hz: np.ndarray, modes) -> np.ndarray:
    """Continuous-time sum of modes g w^2 / (w^2 - omega^2 + 2 j zeta w omega)."""
    om = 2 * np.pi * f_hz
    out = np.zeros(f_hz.shape, dtype=complex)
    for f, z, g in modes:
        w = 2 * np.pi * f
        out += g * w * w / (w * w - om * om + 2j * z * w * om)
    return out


@pytest.mark.parametrize("segment,fs_hz", [(2400, 2400.0), (24000, 24000.0)])
def test_leakage_closed_form_equals_the_lag_sum(segment, fs_hz):
    leak = WindowLeakage(segment, fs_hz)
    r = window_autocorrelation(segment)
    m = np.arange(segment)
    dt = 1.0 / fs_hz
    for f_n, zeta in [(1.0, 1e-5), (42.2, 0.002), (61.1, 0.05), (500.0, 1e-4), (0.3 * fs_hz, 0.002)]:
        w_n = 2 * np.pi * f_n
        p = complex(-zeta * w_n, w_n * np.sqrt(1 - zeta**2))
        for pole in (p, np.conj(p)):
            f = f_n + np.linspace(-5.0, 5.0, 23)
            d = (pole - 2j * np.pi * f) * dt
            direct = np.exp(np.outer(d, m)) @ r / r[0]
            np.testing.assert_allclose(leak.phi(d), direct, rtol=1e-9, err_msg=f"f_n={f_n}, zeta={zeta}")


@pytest.mark.parametrize("offset_bins", [0.0, 0.25, 0.5, 0.75])
def test_leakage_model_recovers_a_mode_from_its_expected_welch_estimate(welch, params, offset_bins):
    # Noise-free E[H1] of one ZOH mode (half-power band 0.17 Hz, bins 0.73 Hz): the leakage model is
    # exact, so f_n and zeta come back to rounding; the bare-mode fit is off by a fraction of a bin
    # and returns the window's resolution as damping.
    fs, df = 24000.0, 24000.0 / welch.nfft
    f_n = 42.0 + offset_bins * df
    f, h = expected_welch_h1([(f_n, ZETA, 1.0)], fs, welch.segment_length, welch.nfft)
    band = (f_n - params.half_width_hz, f_n + params.half_width_hz)
    m = fit_mode(f, h, band, params.min_bins, WindowLeakage(welch.segment_length, fs))
    assert m.leakage_corrected and m.n_bins >= params.min_bins
    assert abs(m.frequency_hz / f_n - 1) < 1e-8
    assert abs(m.damping_ratio / ZETA - 1) < 1e-5
    bare = fit_mode(f, h, band, params.min_bins, None)
    assert abs(bare.frequency_hz / f_n - 1) < 1e-3  # measured <= 0.05 % (0.02 bins) at 42 Hz
    assert bare.damping_ratio > 4 * ZETA  # resolution-limited


def test_expected_welch_estimate_of_table1_modes(welch, params):
    # All eight experimental Table 1 modes together (mixed signs): automatic picking finds them; the
    # remaining bias comes from the neighbours, which the line background only approximates (largest for
    # the 183/193 Hz pair, 10 Hz apart). Budget: 0.1 % in f_n (a tenth of the 1 % requirement), 5 % in zeta.
    gains = [1.0, -0.3, 0.8, -0.5, 0.4, 0.3, -0.3, 0.2]
    modes = [(f, ZETA, g) for f, g in zip(TABLE1_EXPERIMENT_HZ, gains, strict=True)]
    f, h = expected_welch_h1(modes, 24000.0, welch.segment_length, welch.nfft)
    found = identify_modes(f, h, params, leakage=WindowLeakage(welch.segment_length, 24000.0))
    got = np.array([m.frequency_hz for m in found])
    assert got.shape == (8,)
    np.testing.assert_allclose(got, TABLE1_EXPERIMENT_HZ, rtol=1e-3)
    np.testing.assert_allclose([m.damping_ratio for m in found], ZETA, rtol=0.05)


def test_synthetic_noisy_frfs_on_a_1hz_grid(params):
    # The true FRFs of the eight Table 1 modes sampled at 1 Hz (the peaks fall between bins), two FRFs
    # with different residues and 2 % complex noise: frequencies within 0.2 %.
    rng = np.random.default_rng(4)
    f = np.arange(0.0, 601.0)
    h = []
    for gains in ([1.0, -0.3, 0.8, -0.5, 0.4, 0.3, -0.3, 0.2], [0.5, 0.4, -1.0, 0.3, 0.6, -0.2, 0.5, 0.3]):
        clean = modal_frf(f, [(fr, ZETA, g) for fr, g in zip(TABLE1_EXPERIMENT_HZ, gains, strict=True)])
        noise = 0.02 / np.sqrt(2) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        h.append(clean * (1 + noise))
    bare = dataclasses.replace(params, leakage_correction=False)
    found = identify_modes(f, np.array(h), bare)
    got = np.array([m.frequency_hz for m in found])
    assert got.shape == (8,)
    np.testing.assert_allclose(got, TABLE1_EXPERIMENT_HZ, rtol=2e-3)
    # one FRF, given search bands instead of automatic picking
    bands = [(fr - 2, fr + 2) for fr in TABLE1_EXPERIMENT_HZ]
    single = identify_modes(f, h[0], bare, bands=bands)
    np.testing.assert_allclose([m.frequency_hz for m in single], TABLE1_EXPERIMENT_HZ, rtol=2e-3)


@pytest.mark.parametrize("leakage_correction", [True, False])
def test_end_to_end_two_modes_from_a_white_noise_time_series(params, welch, leakage_correction):
    # 60 s at 2400 Hz with 2400-point segments (1 Hz bins, the paper's resolution), two lightly damped
    # modes, 1 % output noise: WelchEstimator -> H1 -> identification within 0.5 %.
    fs = 2400.0
    rng = np.random.default_rng(8)
    x = rng.standard_normal(int(60 * fs))
    truth = [(42.3, ZETA, 1.0), (88.6, ZETA, 0.6)]
    y = sum(signal.lfilter(*zoh_mode(f, z, g, fs), x) for f, z, g in truth)
    y = y + 0.01 * np.std(y) * rng.standard_normal(x.size)
    p = dataclasses.replace(welch, segment_length=2400, nfft=2400)
    est = WelchEstimator(p, fs, ("a_y", "y_cor"))
    for k in range(0, x.size, 4800):
        est.process(np.vstack([x[k:k + 4800], y[k:k + 4800]]))
    ip = dataclasses.replace(params, leakage_correction=leakage_correction)
    found = identify_from_spectrum(est.result(), [("a_y", "y_cor")], ip)
    got = np.array([m.frequency_hz for m in found])
    assert got.shape == (2,)
    np.testing.assert_allclose(got, [f for f, _, _ in truth], rtol=5e-3)
    for m in found:
        assert m.frequency_std_hz < 0.2 and m.n_bins >= params.min_bins
        assert m.band_hz[0] < m.frequency_hz < m.band_hz[1]
    zeta = np.array([m.damping_ratio for m in found])
    if leakage_correction:  # the window's smoothing is undone: the true damping within a factor 1.5
        assert np.all((zeta > ZETA / 1.5) & (zeta < ZETA * 1.5))
    else:  # the bare fit reports about the window's resolution instead
        assert np.all(zeta > 2 * ZETA)


def test_peak_picking_respects_range_and_prominence(params):
    f = np.arange(0.0, 601.0)
    h = modal_frf(f, [(22.0, ZETA, 1.0), (42.2, ZETA, 1.0), (88.3, ZETA, 0.5)])
    np.testing.assert_allclose(find_peaks(f, h, params), [42.0, 88.0])  # 22 Hz is below f_min_hz
    strict = dataclasses.replace(params, prominence_db=200.0)
    assert find_peaks(f, h, strict).size == 0


def test_bad_input_is_rejected(params):
    f = np.arange(0.0, 101.0)
    h = modal_frf(f, [(42.2, ZETA, 1.0)])
    with pytest.raises(ValueError, match="fewer than min_bins"):
        fit_mode(f, h, (41.0, 43.0), params.min_bins)
    with pytest.raises(ValueError, match="no WindowLeakage"):
        identify_modes(f, h, params)
    with pytest.raises(ValueError, match="shape"):
        identify_modes(f, h[:-1], dataclasses.replace(params, leakage_correction=False))
    with pytest.raises(ValueError, match="sigma"):
        fit_mode(f, h, (37.0, 47.0), params.min_bins, sigma=np.ones(3))
    with pytest.raises(ValueError, match="no frequency bin"):
        identify_modes(f, h, dataclasses.replace(params, leakage_correction=False), bands=[(200.0, 300.0)])
    with pytest.raises(ValueError, match="increasing"):
        fit_mode(f[::-1], h, (37.0, 47.0), params.min_bins)


@pytest.mark.parametrize("field,value", [("half_width_hz", 0.0), ("min_bins", 3), ("prominence_db", -1.0),
                                         ("f_min_hz", 600.0), ("max_frequency_std_bins", np.nan),
                                         ("leakage_correction", 1)])
def test_invalid_params_are_rejected(params, field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(params, **{field: value})


def test_leakage_model_validates_its_arguments():
    with pytest.raises(ValueError, match="segment_length"):
        WindowLeakage(2, 24000.0)
    with pytest.raises(ValueError, match="fs_hz"):
        WindowLeakage(24000, -1.0)


@pytest.mark.slow
def test_table1_modes_from_a_60s_record_at_24khz(params, welch):
    # The paper's setting: 60 s at 24 kHz, 24 000-point window, nfft 32 768, the eight Table 1 modes in
    # one output, white-noise input, 1 % output noise. Requirement downstream: within 1 %; trials gave
    # <= 0.12 % with the leakage fit.
    fs = 24000.0
    rng = np.random.default_rng(0)
    x = rng.standard_normal(int(60 * fs))
    gains = [1.0, -0.3, 0.8, -0.5, 0.4, 0.3, -0.3, 0.2]
    y = sum(signal.lfilter(*zoh_mode(f, ZETA, g, fs), x) for f, g in zip(TABLE1_EXPERIMENT_HZ, gains, strict=True))
    y = y + 0.01 * np.std(y) * rng.standard_normal(x.size)
    est = WelchEstimator(welch, fs, ("a", "y"))
    est.process(np.vstack([x, y]))
    found = identify_from_spectrum(est.result(), [("a", "y")], params)
    np.testing.assert_allclose([m.frequency_hz for m in found], TABLE1_EXPERIMENT_HZ, rtol=1e-2)
    np.testing.assert_allclose([m.frequency_hz for m in found], TABLE1_EXPERIMENT_HZ, rtol=3e-3)
