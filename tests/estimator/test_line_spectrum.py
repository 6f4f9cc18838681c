"""Whole-period line amplitudes of a periodic multi-sine, and Eq. 29's line form against its Welch form."""

import numpy as np
import pytest
from scipy import fft

from bench.config import build, load_config
from estimator.line_spectrum import LineSpectrumEstimator
from estimator.rms_error import PhaseErrorParams, rms_from_lines, rms_phase_error
from estimator.welch import WelchEstimator, WelchParams
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model

FS = 24000.0


def _periodic(period, bins, c):
    """One period with x(t) = sum_k Re(C_k exp(2 pi i k t / T))."""
    spec = np.zeros((c.shape[0], period // 2 + 1), dtype=complex)
    spec[:, bins] = c * period / 2
    return fft.irfft(spec, n=period, axis=1)


def test_amplitudes_noise_and_block_invariance():
    rng = np.random.default_rng(4)
    period, bins = 2400, np.arange(3, 400, 7)
    c = rng.standard_normal((3, bins.size)) + 1j * rng.standard_normal((3, bins.size))
    x = np.tile(_periodic(period, bins, c), 5) + 0.05 * rng.standard_normal((3, 5 * period))
    results = []
    for block in (240, 1000, 24000, 1):
        est = LineSpectrumEstimator(FS, period, bins, 3)
        for k in range(0, x.shape[1] + 300, block):  # 300 samples more than the record: ignored
            est.process(x[:, k:k + block])
        results.append(est.result())
    ref = results[0]
    for r in results[1:]:
        np.testing.assert_allclose(r.amplitude, ref.amplitude, rtol=0, atol=1e-12)
    assert ref.n_periods == 5
    np.testing.assert_allclose(ref.f_hz, bins * FS / period)
    # White noise of std 0.05: each line's amplitude scatters by 0.05 sqrt(2 / N) per period, / sqrt(5).
    sigma = 0.05 * np.sqrt(2 / period) / np.sqrt(5)
    assert np.max(np.abs(ref.amplitude - c)) < 6 * sigma
    assert np.median(np.sqrt(ref.variance / 2)) == pytest.approx(sigma, rel=0.25)
    p = ref.cross_power()
    np.testing.assert_allclose(np.einsum("iik->ik", p).real, np.abs(ref.amplitude) ** 2 / 2)
    with pytest.raises(ValueError, match="period"):
        LineSpectrumEstimator(FS, period, bins, 3).result()
    with pytest.raises(ValueError, match="bins"):
        LineSpectrumEstimator(FS, period, [5, 5], 3)


@pytest.fixture(scope="module")
def paper():
    cfg = load_config()
    model = paper_model(build(PaperModelParams, cfg["model"]["paper"], "model.paper"))
    params = build(PhaseErrorParams, cfg["analysis"]["phase_error"], "analysis.phase_error")
    return model, params, build(LowPassParams, cfg["meter"]["lowpass"], "meter.lowpass"), cfg


@pytest.mark.parametrize("period_s", [19.0, 12.0])
def test_line_form_matches_the_welch_form_with_lines_inside_the_resonances(paper, period_s):
    """Correlated directions, uneven line levels; lines 1-150 Hz every 1/T (3.0 and 1.9 lines per
    narrowest half-power bandwidth of the paper's model): the line sum over the measured amplitudes and
    the Welch integral agree within 2 %."""
    model, params, lowpass, cfg = paper
    period = int(period_s * FS)
    bins = np.arange(int(period_s), int(150 * period_s) + 1)
    rng = np.random.default_rng(int(period_s))
    level = np.array([0.01, 0.02, 0.02, 0.05, 0.05, 0.05])[:, None] * (1 + 0.5 * rng.random((6, bins.size)))
    mix = np.eye(6) + 0.3 * rng.standard_normal((6, 6))  # correlated directions
    mix[3, 1] = 5.0  # alpha_Rx coherent with a_y: the two dominant inputs of y_cor (Fig. 5)
    c = mix @ (level * np.exp(2j * np.pi * rng.random((6, bins.size))))
    c *= np.sqrt(2 / bins.size)
    one = _periodic(period, bins, c)
    welch = WelchEstimator(build(WelchParams, cfg["estimator"]["welch"], "estimator.welch"), FS,
                           ("a_x", "a_y", "a_z", "alpha_Rx", "alpha_Ry", "alpha_Rz"))
    lines = LineSpectrumEstimator(FS, period, bins, 6)
    for _ in range(2):
        welch.process(one)
        lines.process(one)
    cs = welch.result()
    keep = (cs.f_hz >= 0.5) & (cs.f_hz <= 200.0)
    phi = np.transpose(cs.g[:, :, keep], (1, 0, 2))  # Eq. 29's convention E[A_i conj A_j]
    by_welch = rms_phase_error(model, cs.f_hz[keep], phi, params, lowpass).sigma_rad
    ls = lines.result()
    np.testing.assert_allclose(ls.amplitude, c, rtol=0, atol=1e-9 * np.max(np.abs(c)))
    by_lines = rms_from_lines(model, ls.f_hz, ls.cross_power(), params, lowpass).sigma_rad
    assert by_lines == pytest.approx(by_welch, rel=0.02)


def test_cross_power_input_is_checked(paper):
    model, params, lowpass, _ = paper
    bad = np.zeros((6, 6, 2), dtype=complex)
    bad[0, 1, 0] = 1.0  # not Hermitian
    bad[0, 0] = bad[1, 1] = 1.0
    with pytest.raises(ValueError, match="Hermitian"):
        rms_from_lines(model, [40.0, 41.0], bad, params, lowpass)
