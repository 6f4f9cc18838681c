"""Eq. 29 on the 1-D reduction: closed-form single-DOF integral, exactness where the reduction is exact."""

import numpy as np
import pytest

from estimator.one_dof_error import a_y_psd_at, one_dof_comparison
from estimator.rms_error import FineGridParams, PhaseErrorParams, rms_phase_error
from meter.modal import ModalModel
from meter.one_dof import one_dof_reduction
from meter.paper_model import PaperModelParams, paper_model

A = 5e-6


def _params(sidebands="paper"):
    return PhaseErrorParams(drive_amplitude_m=A, sidebands=sidebands,
                            grid=FineGridParams(base_step_hz=0.02, half_bandwidths=200.0))


def test_white_a_y_without_filter_gives_the_sdof_integral():
    """int_0^inf |H|^2 df = 1 / (8 zeta w_n^3) for H = 1 / (w_n^2 - w^2 + 2 j zeta w_n w)."""
    red = one_dof_reduction(paper_model(PaperModelParams(damping_ratio=0.01)))
    f = np.linspace(0.0, 4000.0, 8001)
    phi = np.zeros((6, f.size))
    phi[1] = 3e-7
    res = rms_phase_error(red.as_modal_model(), f, phi, _params(), None, f3_hz=87.0, sensitivity_rad_s_per_kg=-1.0)
    wn = 2 * np.pi * red.frequency_hz
    gain = (red.participating_mass_kg / red.mass_kg) ** 2
    closed = (2 / A) ** 2 * gain * 3e-7 / (8 * red.damping_ratio * wn**3)
    assert res.variance_rad2 == pytest.approx(closed, rel=2e-3)  # the tail above 4 kHz: ~1e-9 of it


def _two_mode_model():
    """A Coriolis mode with rotation coupling and a drive mode that y_cor does not see: the 1-D reduction
    at the zero-crossing origin is exact for it (not a model anything was tuned on)."""
    f_dis = np.zeros((2, 6))
    f_dis[0, 1] = 0.004  # a_y
    f_dis[0, 3] = -5.0e-5  # alpha_Rx: z0 = 12.5 mm
    f_dis[1, 5] = 0.002
    return ModalModel(
        name="two", frequencies_hz=[33.0, 71.0], damping_ratios=[0.003, 0.002], mode_types=("coriolis", "actuation"),
        c_red_per_kg_s=np.zeros((2, 2)), f_dis=f_dis, b_act=np.array([0.0, 90.0]),
        gamma_s1=np.array([120.0, 25.0]), gamma_s2=np.array([120.0, -25.0]),
    )


def test_reduction_is_exact_for_a_single_coriolis_mode_with_rotation():
    from meter.lowpass import LowPassParams

    model = _two_mode_model()
    f = np.linspace(1.0, 500.0, 999)
    phi = np.vstack([np.full(f.size, 1e-6), np.full(f.size, 2e-6), np.full(f.size, 1e-6),
                     np.full(f.size, 3e-3), np.zeros(f.size), np.full(f.size, 1e-3)])
    cmp = one_dof_comparison(model, f, phi, _params("both"), LowPassParams(order=2, cutoff_hz=4.0))
    assert cmp.reduction.origin_shift_m[2] == pytest.approx(0.0125, rel=1e-12)
    assert cmp.full.per_direction_rad2[3] > 0.1 * cmp.full.variance_rad2  # the rotation matters here
    # Exact in the integrand; the two integrals run on different refined grids (the full model's also
    # refines around its drive mode), which leaves quadrature differences of a few 1e-5.
    assert cmp.relative_error == pytest.approx(0.0, abs=1e-4)
    # Without the origin shift (a_y at O only) the rotation's share is missing.
    at_o = one_dof_comparison(model, f, phi, _params("both"), LowPassParams(order=2, cutoff_hz=4.0),
                              reduction=one_dof_reduction(model, origin_shift_m=[0.0, 0.0, 0.0]))
    assert at_o.relative_error < -0.05


def test_a_y_at_shifted_origin_from_cross_spectrum():
    """Phi'_yy = Phi_yy + z^2 Phi_RxRx - 2 z Re Phi_y,Rx (a_y' = a_y - z alpha_Rx)."""
    nf = 3
    z = 0.01
    p = np.zeros((6, 6, nf), dtype=complex)
    p[1, 1] = 2.0
    p[3, 3] = 5.0
    p[1, 3] = 0.5 + 0.2j
    p[3, 1] = np.conj(p[1, 3])
    got = a_y_psd_at(np.arange(nf), p, [0.0, 0.0, z])
    np.testing.assert_allclose(got, 2.0 + z**2 * 5.0 - 2 * z * 0.5)
    diag = np.zeros((6, nf))
    diag[1], diag[3] = 2.0, 5.0
    np.testing.assert_allclose(a_y_psd_at(np.arange(nf), diag, [0.0, 0.0, z]), 2.0 + z**2 * 5.0)


def test_paper_model_on_vc_c_within_a_few_percent():
    """The paper's claim: the 1-D reading predicts the Coriolis displacement of mode 1 (error < 5 % here)."""
    from bench.config import build, load_config
    from estimator.vibration_criteria import VcSpectrumParams, vc_psd6
    from meter.lowpass import LowPassParams

    cfg = load_config()
    f, phi = vc_psd6("VC-C", build(VcSpectrumParams, cfg["analysis"]["vc"], "analysis.vc"))
    cmp = one_dof_comparison(paper_model(PaperModelParams()), f, phi, PhaseErrorParams(), LowPassParams())
    assert -0.05 < cmp.relative_error < 0.0  # the other modes' tails are missing, so it under-counts
    assert cmp.reduced.flow_error_kg_s == pytest.approx(cmp.reduced.sigma_rad / abs(cmp.full.sensitivity_rad_s_per_kg))
