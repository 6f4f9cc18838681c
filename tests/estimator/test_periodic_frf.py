"""Periodic multi-sine MIMO FRF: exactness, block-split invariance, noise and nonlinear-distortion levels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from estimator.multisine import orthogonal_multisine
from estimator.periodic_frf import PeriodicFrfEstimator, PeriodicFrfParams

FS = 1000.0
N = 512
BINS = np.arange(4, 240, 3)


def filters(n_out: int, n_in: int) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """A well-damped MIMO system of 4th-order Chebyshev filters (transients die within a period)."""
    return [[signal.cheby1(4, 1.0, 0.2 + 0.1 * o + 0.05 * i) for i in range(n_in)] for o in range(n_out)]


def run(n_in: int, n_out: int, params: PeriodicFrfParams, seed: int = 0):
    """Inputs and outputs of the whole run (lfilter from rest) and the true FRF at the lines."""
    rng = np.random.default_rng(seed)
    x = orthogonal_multisine(n_in, N, BINS, params.n_realisations, rng)
    u = np.concatenate([np.tile(x[r], (1, params.periods_per_block)) for r in range(params.n_realisations)], axis=1)
    sys = filters(n_out, n_in)
    y = np.zeros((n_out, u.shape[1]))
    for o in range(n_out):
        for i in range(n_in):
            y[o] += signal.lfilter(*sys[o][i], u[i])
    w = 2 * np.pi * BINS / N
    h_true = np.array([[signal.dlti(*sys[o][i], dt=1 / FS).freqresp(w)[1] for i in range(n_in)]
                       for o in range(n_out)])
    return u, y, h_true


def estimate(params, u, y, n_in, n_out, blocks=None):
    est = PeriodicFrfEstimator(params, FS, N, BINS, n_in, n_out)
    if blocks is None:
        est.process(u, y)
    else:
        edges = np.concatenate([[0], np.cumsum(blocks)])
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            est.process(u[:, a:b], y[:, a:b])
    assert est.complete
    return est.result()


def test_noise_free_equals_true_frf():
    params = PeriodicFrfParams(n_realisations=3, transient_periods=2, periods_per_realisation=3)
    u, y, h_true = run(3, 2, params)
    res = estimate(params, u, y, 3, 2)
    np.testing.assert_allclose(res.f_hz, BINS * FS / N)
    assert np.max(np.abs(res.H - h_true)) < 1e-9 * np.max(np.abs(h_true))
    assert np.max(res.sigma_noise) < 1e-9 * np.max(np.abs(h_true))
    assert np.all(np.isnan(res.sigma_total))  # R = n_in: no realisation degree of freedom
    np.testing.assert_allclose(res.condition, 1.0, rtol=1e-9)  # orthogonal multisines
    np.testing.assert_allclose(res.u_rms, 1.0, rtol=1e-9)


def test_transient_is_discarded():
    params = PeriodicFrfParams(n_realisations=2, transient_periods=0, periods_per_realisation=3)
    u, y, h_true = run(2, 2, params)
    res = estimate(params, u, y, 2, 2)
    assert np.max(np.abs(res.H - h_true)) > 1e-6 * np.max(np.abs(h_true))  # from rest: not steady


def test_block_split_invariance():
    params = PeriodicFrfParams(n_realisations=4, transient_periods=1, periods_per_realisation=3)
    u, y, _ = run(2, 2, params)
    y = y + 1e-3 * np.random.default_rng(5).standard_normal(y.shape)
    whole = estimate(params, u, y, 2, 2)
    rng = np.random.default_rng(1)
    blocks = rng.integers(0, 3 * N, size=200)
    blocks = blocks[np.cumsum(blocks) < u.shape[1]]
    split = estimate(params, u, y, 2, 2, blocks=list(blocks) + [u.shape[1] - int(np.sum(blocks))])
    for name in ("H", "sigma_noise", "sigma_total", "u_rms"):
        a, b = getattr(whole, name), getattr(split, name)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a)), name


def test_noise_sigma_matches_the_true_one():
    n_in, n_out, sigma_y = 2, 2, 2e-3
    params = PeriodicFrfParams(n_realisations=4, transient_periods=1, periods_per_realisation=16)
    u, y, h_true = run(n_in, n_out, params)
    rng = np.random.default_rng(7)
    res = estimate(params, u, y + sigma_y * rng.standard_normal(y.shape), n_in, n_out)
    # white noise sigma: DFT (rfft / N) std sigma / sqrt(N) per period, mean over P periods
    x = orthogonal_multisine(n_in, N, BINS, params.n_realisations, np.random.default_rng(0))
    u_lines = np.fft.rfft(x, axis=-1)[..., BINS] / N  # (R, n_in, n_lines)
    w = np.linalg.pinv(np.transpose(u_lines, (2, 1, 0)))  # (n_lines, R, n_in)
    true = sigma_y / np.sqrt(N * params.periods_per_realisation) * np.sqrt(np.sum(np.abs(w) ** 2, axis=1))
    ratio = res.sigma_noise / true.T[None, :, :]
    assert 0.8 < np.median(ratio) < 1.2
    # linear system: realisation scatter = noise only
    assert 0.8 < np.median(res.sigma_total / res.sigma_noise) < 1.25
    # and the actual error is of the predicted size
    err = np.abs(res.H - h_true) / res.sigma_noise
    assert 0.7 < np.sqrt(np.mean(err**2)) < 1.3


def test_nonlinear_distortion_shows_in_total_sigma():
    n_in, n_out = 2, 2
    params = PeriodicFrfParams(n_realisations=8, transient_periods=1, periods_per_realisation=4)
    u, y, _ = run(n_in, n_out, params)
    rng = np.random.default_rng(3)
    y_nl = y + 0.05 * y**3 + 1e-4 * rng.standard_normal(y.shape)
    res = estimate(params, u, y_nl, n_in, n_out)
    assert np.median(res.sigma_total / res.sigma_noise) > 10
    assert np.median(res.sigma_nonlinear) > 0.9 * np.median(res.sigma_total)


def test_validation():
    with pytest.raises(ValueError, match="periods_per_realisation"):
        PeriodicFrfParams(n_realisations=2, transient_periods=0, periods_per_realisation=1)
    with pytest.raises(ValueError, match="n_realisations"):
        PeriodicFrfEstimator(PeriodicFrfParams(2, 0, 2), FS, N, BINS, n_in=3, n_out=1)
    est = PeriodicFrfEstimator(PeriodicFrfParams(2, 0, 2), FS, N, BINS, n_in=2, n_out=1)
    with pytest.raises(ValueError, match="incomplete"):
        est.result()
