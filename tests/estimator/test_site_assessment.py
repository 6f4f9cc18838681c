"""Site assessment numerics: Eq. 29 with the full cross-spectrum, the 1/3-octave budget, VC class, windows."""

import numpy as np
import pytest
from scipy.integrate import trapezoid

from estimator.rms_error import FineGridParams, PhaseErrorParams, integration_grid, rms_phase_error
from estimator.site_assessment import (
    Eq29Operator,
    error_budget,
    third_octave_bands,
    vc_class_per_band,
    windowed_summary,
)
from estimator.transmissibility import CasingTransfer, demodulation_weight, drive_frequency_hz
from estimator.vibration_criteria import vc_acceleration_psd
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model

MODEL = paper_model(PaperModelParams())
PARAMS = PhaseErrorParams()
LOWPASS = LowPassParams()
F = np.arange(2.0, 600.0, 0.75)
SHAPE = 1e-4 / (1 + (F / 60.0) ** 2)


def _correlated(c: float) -> np.ndarray:
    """a_y = a, alpha_Rx = c a (fully correlated), a_z independent: phi (6, 6, nf)."""
    phi = np.zeros((6, 6, F.size), dtype=complex)
    phi[1, 1] = SHAPE
    phi[3, 3] = c * c * SHAPE
    phi[1, 3] = phi[3, 1] = c * SHAPE
    phi[2, 2] = 0.5 * SHAPE
    return phi


def test_full_cross_spectrum_against_hand_integral_and_diagonal_only():
    c = 30.0  # rad/s^2 per m/s^2: alpha_Rx = 30 a_y
    full = rms_phase_error(MODEL, F, _correlated(c), PARAMS, LOWPASS)
    flipped = rms_phase_error(MODEL, F, _correlated(-c), PARAMS, LOWPASS)
    diag = rms_phase_error(MODEL, F, np.real(np.einsum("iik->ik", _correlated(c))), PARAMS, LOWPASS)
    # hand form: a_y and alpha_Rx act through one combined transfer T_y + c T_Rx
    transfer = CasingTransfer(MODEL, 0.0, "act_cor")
    f3 = drive_frequency_hz(MODEL)
    g = integration_grid(F[0], F[-1], transfer, PARAMS.grid, f3, LOWPASS.cutoff_hz, F)
    t = transfer(g)[1]
    w = (2 / PARAMS.drive_amplitude_m) ** 2 * demodulation_weight(g, f3, LOWPASS, PARAMS.sample_rate_hz)
    p = np.interp(g, F, SHAPE)
    hand = trapezoid(w * (np.abs(t[1] + c * t[3]) ** 2 + 0.5 * np.abs(t[2]) ** 2) * p, g)
    assert full.variance_rad2 == pytest.approx(hand, rel=1e-9)
    # the cross terms matter: with opposite correlation the error changes, the diagonal form cannot see it
    assert abs(full.cross_rad2) > 0.05 * full.variance_rad2
    assert full.sigma_rad != pytest.approx(flipped.sigma_rad, rel=0.05)
    assert diag.variance_rad2 == pytest.approx(full.variance_rad2 - full.cross_rad2, rel=1e-9)


@pytest.mark.parametrize("c", [0.0, 30.0, -12.0])
def test_operator_equals_rms_phase_error(c):
    op = Eq29Operator(MODEL, F, PARAMS, LOWPASS)
    phi = _correlated(c)
    assert op.variance(phi) == pytest.approx(rms_phase_error(MODEL, F, phi, PARAMS, LOWPASS).variance_rad2,
                                             rel=1e-9)
    diag = np.real(np.einsum("iik->ik", phi))
    assert op.variance(diag) == pytest.approx(rms_phase_error(MODEL, F, diag, PARAMS, LOWPASS).variance_rad2,
                                              rel=1e-9)


def test_operator_on_a_coarser_grid_keeps_its_own_integration_grid():
    coarse = PhaseErrorParams(grid=FineGridParams(base_step_hz=0.5))
    op = Eq29Operator(MODEL, F, coarse, LOWPASS)
    assert op.variance(_correlated(5.0)) == pytest.approx(
        rms_phase_error(MODEL, F, _correlated(5.0), coarse, LOWPASS).variance_rad2, rel=1e-9)


def test_third_octave_bands_are_iec_base_10_and_contiguous():
    centres, edges = third_octave_bands(1.0, 100.0)
    assert centres[0] == pytest.approx(1.0) and centres[-1] == pytest.approx(100.0)
    assert centres.size == 21
    np.testing.assert_allclose(edges[1:-1], np.sqrt(centres[:-1] * centres[1:]), rtol=1e-12)


def test_budget_sums_to_the_total_and_splits_cross_terms():
    res = rms_phase_error(MODEL, F, _correlated(30.0), PARAMS, LOWPASS)
    _, edges = third_octave_bands(F[0] * 1.2, F[-1] / 1.2)
    b = error_budget(res, edges)
    assert b.band_rad2.sum() + b.outside_rad2 == pytest.approx(res.variance_rad2, rel=1e-12)
    assert b.cross_rad2.sum() == pytest.approx(res.cross_rad2, rel=0.05)
    assert b.direction_rad2[0].sum() == 0.0  # a_x carries nothing here
    assert np.all(np.diff(b.cumulative_rad2) >= -1e-30)


def test_vc_class_of_a_site_between_two_curves():
    f = np.arange(0.5, 120.0, 0.05)
    # a floor at 0.7 x VC-C in velocity (0.49 in power) meets VC-C but not VC-D (= 0.5 x VC-C)
    psd = 0.49 * vc_acceleration_psd("VC-C", f, extend=True)
    centres, _ = third_octave_bands(1.0, 100.0)
    vc = vc_class_per_band(f, np.vstack([psd, 0.1 * psd, psd]), centres)
    assert vc.overall == "VC-C"
    inside = (centres >= 4) & (centres <= 80)
    assert set(np.array(vc.met, dtype=object)[inside]) == {"VC-C"}
    assert not vc.defined[centres > 80].any()


def test_vc_class_none_when_the_loosest_curve_is_exceeded():
    f = np.arange(0.5, 120.0, 0.05)
    psd = 4.0 * vc_acceleration_psd("ISO-workshop", f, extend=True)
    centres, _ = third_octave_bands(4.0, 80.0)
    assert vc_class_per_band(f, np.vstack([psd] * 3), centres).overall is None


def test_windowed_summary():
    w = windowed_summary([0, 60, 120, 180], [1.0, 3.0, 2.0, 1.5], 95.0)
    assert w.worst_index == 1
    assert w.percentile_rad == pytest.approx(np.percentile([1.0, 3.0, 2.0, 1.5], 95))
