"""The target SDM of a random run and the time-domain randomisation that realises a drive SDM."""

import numpy as np
import pytest
from scipy import signal

from tests.vibration_control.harness import shaker_spec
from vibration_control import Coherence, random_program
from vibration_control.randomisation import FrameRandomiser, project_psd, psd_factor
from vibration_control.spec import DIRECTIONS


def test_target_sdm_has_the_psds_on_its_diagonal_and_the_specified_coherences():
    spec = shaker_spec()
    prog = random_program(spec, 10.0, 1, coherences=(Coherence("theta_x", "y", 0.64, 30.0),))
    f = np.array([0.5, 5.0, 100.0, 400.0])
    s = prog.target_sdm(f)
    np.testing.assert_allclose(np.einsum("kii->ik", s).real, spec.psd(f), rtol=1e-12)
    np.testing.assert_allclose(s, np.conj(np.swapaxes(s, 1, 2)), rtol=0, atol=0)
    y, tx = DIRECTIONS.index("y"), DIRECTIONS.index("theta_x")
    g = spec.psd(f)
    np.testing.assert_allclose(s[1:, tx, y], 0.8 * np.sqrt(g[tx, 1:] * g[y, 1:]) * np.exp(1j * np.pi / 6), rtol=1e-12)
    assert s[0].max() == 0.0  # below the breakpoints
    off = s[2].copy()
    off[[y, tx], [tx, y]] = 0.0
    assert np.count_nonzero(off - np.diag(np.diag(off))) == 0  # every other pair uncorrelated


def test_unrealisable_coherences_are_refused_and_bad_ones_named():
    # x fully coherent with y and with z in phase, but y and z in antiphase: not a covariance
    coh = (Coherence("x", "y", 1.0), Coherence("x", "z", 1.0), Coherence("y", "z", 1.0, 180.0))
    with pytest.raises(ValueError, match="not realisable at 1 Hz"):
        random_program(shaker_spec(), 10.0, 1, coherences=coh).target_sdm(np.array([1.0, 10.0]))
    with pytest.raises(ValueError, match="coherence must lie"):
        Coherence("x", "y", 1.2)
    with pytest.raises(ValueError, match="two different"):
        Coherence("x", "x", 0.5)
    with pytest.raises(ValueError, match="not controlled"):
        random_program(shaker_spec(), 10.0, 1, coherences=(Coherence("x", "y", 0.5),), controlled=("y",))
    with pytest.raises(ValueError, match="more than one"):
        random_program(shaker_spec(), 10.0, 1, coherences=(Coherence("x", "y", 0.5), Coherence("y", "x", 0.2)))


def test_uncontrolled_directions_have_a_zero_target():
    prog = random_program(shaker_spec(), 10.0, 1, controlled=("theta_z", "y"))
    assert prog.controlled == ("y", "theta_z")
    s = prog.target_sdm(np.array([50.0]))[0]
    assert np.count_nonzero(np.diag(s).real) == 2 and s[1, 1] > 0 and s[5, 5] > 0


def test_psd_factor_and_projection_handle_rank_deficient_and_indefinite_matrices():
    rng = np.random.default_rng(0)
    v = rng.standard_normal((6, 2)) + 1j * rng.standard_normal((6, 2))
    rank2 = v @ v.conj().T
    f = psd_factor(rank2)
    np.testing.assert_allclose(f @ f.conj().T, rank2, atol=1e-12)
    indefinite = rank2 - 2.0 * np.outer(v[:, 0], v[:, 0].conj()) / 3.0 - np.eye(6) * 0.1
    p = project_psd(indefinite)
    assert np.linalg.eigvalsh(p).min() > -1e-12
    # the projection keeps the positive part: the nearest PSD matrix in the Frobenius norm
    w, u = np.linalg.eigh(indefinite)
    np.testing.assert_allclose(p, (u * np.maximum(w, 0)) @ u.conj().T, atol=1e-12)


def test_overlap_added_frames_are_stationary_gaussian_with_the_drive_sdm():
    fs, n = 1000.0, 1000
    bins = np.arange(20, 301)  # 20-300 Hz
    f = bins * fs / n
    # two channels, 0.5 coherent with a 60 degree phase, the second with a falling PSD
    g1, g2 = np.full(f.size, 2e-3), 1e-3 * (100.0 / f)
    s = np.zeros((f.size, 2, 2), dtype=complex)
    s[:, 0, 0], s[:, 1, 1] = g1, g2
    s[:, 0, 1] = np.sqrt(0.5 * g1 * g2) * np.exp(1j * np.pi / 3)
    s[:, 1, 0] = np.conj(s[:, 0, 1])
    rnd = FrameRandomiser(n, bins, fs, seed=7, start=300)
    total = 300 + 400 * n // 2
    x = np.zeros((2, total))
    for j in rnd.frames_covering(0, total):
        rnd.add(x, 0, j, rnd.synthesise(j, psd_factor(s)))
    assert np.all(x[:, :300] == 0.0)
    y = x[:, 300 + n:]  # after the first frame's fade-in
    # the variance is flat across the half-frame (the window's squares add to one): no frame-rate modulation
    hop = n // 2
    per_phase = np.mean(y[:, : (y.shape[1] // hop) * hop].reshape(2, -1, hop) ** 2, axis=1)  # (2, hop)
    coarse = per_phase.reshape(2, 10, -1).mean(axis=2)
    assert np.all(np.abs(coarse / coarse.mean(axis=1, keepdims=True) - 1) < 0.05), coarse
    # Gaussian: kurtosis 3
    k = np.mean(y**4, axis=1) / np.mean(y**2, axis=1) ** 2
    assert np.all(np.abs(k - 3.0) < 0.1), k
    # the SDM: Welch PSDs and cross-spectrum at the lines within their scatter (about 0.3 dB here)
    fw, p11 = signal.welch(y[0], fs, window="hann", nperseg=n, noverlap=hop, detrend=False)
    _, p22 = signal.welch(y[1], fs, window="hann", nperseg=n, noverlap=hop, detrend=False)
    _, p12 = signal.csd(y[1], y[0], fs, window="hann", nperseg=n, noverlap=hop, detrend=False)  # E[Y0 conj Y1]
    inner = slice(3, -3)  # away from the band edges, which the window smooths
    for est, tgt in ((p11, g1), (p22, g2)):
        err_db = 10 * np.log10(est[bins][inner] / tgt[inner])
        assert abs(np.mean(err_db)) < 0.1 and np.sqrt(np.mean(err_db**2)) < 0.5, err_db
    coh = np.abs(p12[bins]) ** 2 / (p11[bins] * p22[bins])
    assert np.mean(coh[inner]) == pytest.approx(0.5, abs=0.03)
    assert np.degrees(np.angle(np.sum(p12[bins][inner]))) == pytest.approx(60.0, abs=2.0)
    # the variance is the SDM's integral: sum G df
    np.testing.assert_allclose(np.var(y, axis=1), [g1.sum(), g2.sum()] * np.array(fs / n), rtol=0.03)


def test_frames_covering_a_span():
    rnd = FrameRandomiser(8, np.array([1, 2]), 8.0, seed=0, start=10)
    assert list(rnd.frames_covering(0, 10)) == []
    assert list(rnd.frames_covering(10, 11)) == [0]
    assert list(rnd.frames_covering(17, 19)) == [0, 1, 2]  # frame 0 ends at 18, frame 2 starts at 18
    assert list(rnd.frames_covering(18, 19)) == [1, 2]
    with pytest.raises(ValueError, match="even"):
        FrameRandomiser(7, np.array([1]), 8.0, 0, 0)
