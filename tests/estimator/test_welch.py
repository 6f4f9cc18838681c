"""The streaming Welch estimator against scipy.signal.welch / csd with MATLAB's settings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from bench.config import build, load_config
from estimator.welch import WelchEstimator, WelchParams

FS_HZ = 24000.0  # the paper's NI4472 sample rate (Section 4.1)
RTOL = 1e-10  # required agreement with scipy, relative to the largest |G| of each pair
CHANNELS = ("a", "b", "c")


@pytest.fixture(scope="module")
def params() -> WelchParams:
    return build(WelchParams, load_config()["estimator"]["welch"], "estimator.welch")


@pytest.fixture(scope="module")
def record() -> np.ndarray:
    """5.3 s of three correlated channels with a mean (detrending would change the DC bins)."""
    rng = np.random.default_rng(7)
    n = int(5.3 * FS_HZ)
    e = rng.standard_normal((3, n))
    x = np.vstack([e[0] + 0.3, signal.lfilter([1.0, 0.5], [1.0, -0.9], e[0]) + 0.2 * e[1], e[2] - e[0]])
    return x


@pytest.fixture(scope="module")
def reference(params, record) -> tuple[np.ndarray, np.ndarray]:
    return scipy_matrix(record, params, FS_HZ)


def scipy_matrix(x: np.ndarray, p: WelchParams, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """G[i, j] = scipy.signal.csd(x_i, x_j) with MATLAB's settings (symmetric Hann, no detrend)."""
    kw = dict(fs=fs_hz, window=signal.windows.hann(p.segment_length, sym=True), nperseg=p.segment_length,
              noverlap=p.noverlap, nfft=p.nfft, detrend=False, scaling="density")
    n = x.shape[0]
    g = np.empty((n, n, p.nfft // 2 + 1), dtype=complex)
    for i in range(n):
        for j in range(n):
            f, g[i, j] = signal.csd(x[i], x[j], **kw)
    return f, g


def assert_matrix_close(g: np.ndarray, ref: np.ndarray) -> None:
    for i in range(ref.shape[0]):
        for j in range(ref.shape[1]):
            scale = np.max(np.abs(ref[i, j]))
            np.testing.assert_allclose(g[i, j], ref[i, j], rtol=RTOL, atol=RTOL * scale, err_msg=f"G[{i},{j}]")


def feed(est: WelchEstimator, x: np.ndarray, sizes) -> None:
    start = 0
    for size in sizes:
        est.process(x[:, start:start + size])
        start += size
    est.process(x[:, start:])


def test_defaults_are_matlab_pwelch(params):
    # 24 000-point symmetric Hann, 50 % overlap, nfft = MATLAB's max(256, 2^nextpow2(L)).
    assert params.segment_length == 24000 and params.noverlap == 12000 and params.hop == 12000
    assert params.nfft == max(256, 2 ** int(np.ceil(np.log2(params.segment_length))))
    w = params.window_samples()
    n = np.arange(params.segment_length)
    np.testing.assert_allclose(w, 0.5 - 0.5 * np.cos(2 * np.pi * n / (params.segment_length - 1)), atol=1e-15)


@pytest.mark.parametrize("block", [240, 1000, 24000, 12345, "random", "whole"])
def test_matches_scipy_csd_for_any_block_size(params, record, reference, block):
    f_ref, ref = reference
    est = WelchEstimator(params, FS_HZ, CHANNELS)
    n = record.shape[1]
    if block == "whole":
        sizes = []
    elif block == "random":
        sizes = np.random.default_rng(3).integers(0, 30000, size=200)
        sizes = sizes[np.cumsum(sizes) < n]
    else:
        sizes = [block] * (n // block)
    feed(est, record, sizes)
    assert est.n_pending < params.segment_length
    cs = est.result()
    np.testing.assert_allclose(cs.f_hz, f_ref, rtol=0, atol=1e-12)
    assert cs.n_averages == (n - params.noverlap) // params.hop
    assert_matrix_close(cs.g, ref)
    # the helpers return the same numbers as scipy's welch and csd
    _, pb = signal.welch(record[1], fs=FS_HZ, window=params.window_samples(), noverlap=params.noverlap,
                         nfft=params.nfft, detrend=False)
    np.testing.assert_allclose(cs.psd("b"), pb, rtol=RTOL, atol=RTOL * pb.max())
    np.testing.assert_allclose(cs.csd("c", "a"), ref[2, 0], rtol=RTOL, atol=RTOL * np.abs(ref[2, 0]).max())


@pytest.mark.parametrize("overlap,nfft", [(0.0, 2400), (0.75, 2401), (0.3, 4096)])
def test_other_settings_match_scipy(record, overlap, nfft):
    p = WelchParams(segment_length=2400, overlap_fraction=overlap, nfft=nfft, window="hann_symmetric")
    x = record[:, :50_000]
    est = WelchEstimator(p, 2400.0, CHANNELS)
    feed(est, x, [777] * 60)
    _, ref = scipy_matrix(x, p, 2400.0)
    assert_matrix_close(est.result().g, ref)


def test_matrix_is_hermitian_with_real_diagonal(params, record):
    est = WelchEstimator(params, FS_HZ, CHANNELS)
    est.process(record)
    g = est.result().g
    np.testing.assert_array_equal(g, np.conj(g.transpose(1, 0, 2)))
    assert np.all(g[np.arange(3), np.arange(3)].imag == 0)


def test_auto_spectra_are_the_matrix_diagonal_to_the_bit(params, record):
    est = WelchEstimator(params, FS_HZ, CHANNELS)
    est.process(record)
    g = est.result().g
    np.testing.assert_array_equal(est.auto_spectra(), g[np.arange(3), np.arange(3)].real)
    with pytest.raises(ValueError, match="no complete segment"):
        WelchEstimator(params, FS_HZ, CHANNELS).auto_spectra()


def test_reset_starts_a_new_record(params, record, reference):
    est = WelchEstimator(params, FS_HZ, CHANNELS)
    est.process(np.random.default_rng(0).standard_normal((3, 40000)))
    est.reset()
    assert est.n_averages == 0 and est.n_pending == 0
    est.process(record)
    assert_matrix_close(est.result().g, reference[1])


def test_bad_input_is_rejected(params):
    est = WelchEstimator(params, FS_HZ, CHANNELS)
    with pytest.raises(ValueError, match="no complete segment"):
        est.result()
    block = np.zeros((3, 100))
    block[1, 5] = np.nan
    with pytest.raises(ValueError, match="NaN or inf in channel.* b"):
        est.process(block)
    block[1, 5] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        est.process(block)
    with pytest.raises(ValueError, match=r"shape \(3, n_samples\)"):
        est.process(np.zeros((2, 100)))
    with pytest.raises(ValueError, match=r"shape \(3, n_samples\)"):
        est.process(np.zeros(100))
    with pytest.raises(ValueError, match="real-valued"):
        est.process(np.zeros((3, 10), dtype=complex))
    assert est.n_pending == 0  # rejected blocks leave no trace
    with pytest.raises(ValueError, match="fs_hz"):
        WelchEstimator(params, 0.0, CHANNELS)
    with pytest.raises(ValueError, match="unique"):
        WelchEstimator(params, FS_HZ, ("a", "a"))
    with pytest.raises(ValueError, match="unknown channel"):
        est.process(np.zeros((3, params.segment_length)))
        est.result().psd("z")


@pytest.mark.parametrize("field,value", [("segment_length", 1), ("overlap_fraction", 1.0),
                                         ("overlap_fraction", -0.1), ("nfft", 1000), ("window", "hann")])
def test_invalid_params_are_rejected(params, field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(params, **{field: value})
