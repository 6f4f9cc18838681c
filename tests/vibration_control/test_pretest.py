"""The pre-test measures the drive-to-casing FRF of the platform it is connected to, within its noise."""

import numpy as np
import pytest

from stewart.linear import frequency_response
from tests.vibration_control.harness import Plant, scaled_platform
from vibration_control import PretestParams
from vibration_control.pretest import Pretest

FS = 2400.0


def _run_pretest(frequency: float, mass: float) -> tuple:
    p = scaled_platform(frequency, mass, seed=11)
    plant = Plant(p, FS)
    pre = Pretest(PretestParams(), FS, 1.0, 550.0)
    r = plant.casing_matrix
    done = 0
    while done < pre.n_samples:
        n = min(777, pre.n_samples - done)
        pre.process(done, r @ plant.process(pre.drive(done, n)))
        done += n
    assert pre.complete
    res = pre.result()
    h_true = np.einsum("ijk,jl->kil", frequency_response(p, res.f_hz, fs_hz=FS), plant._to_force)
    return res, h_true


def test_pretest_frf_matches_the_platform_within_its_noise_level():
    for frequency, mass in ((1.0, 1.0), (0.75, 1.25)):
        res, h_true = _run_pretest(frequency, mass)
        band = (res.f_hz >= 5.0) & (res.f_hz <= 500.0)
        err2 = np.abs(res.H - h_true)[band] ** 2
        # the stated noise level is the actual error's: mean |e|^2 against the mean estimated variance
        ratio = np.mean(err2) / np.mean(res.sigma_noise[band] ** 2)
        assert 0.7 < ratio < 1.4, ratio
        rel = np.linalg.norm(res.H - h_true, axis=(1, 2)) / np.linalg.norm(h_true, axis=(1, 2))
        assert np.max(rel[band]) < 0.02, np.max(rel[band])
        assert np.median(res.relative_noise[band]) < 3e-3
        assert res.duration_s == 6 * 3 * 2.0


def test_interpolation_is_exact_at_the_pretest_lines_and_close_between():
    res, _ = _run_pretest(1.0, 1.0)
    np.testing.assert_allclose(res.at(res.f_hz), res.H, rtol=1e-12, atol=0)
    p = scaled_platform(seed=11)
    f_fine = np.arange(100, 5500) * 0.1  # 10-550 Hz, ten lines per pre-test line
    h_fine = np.einsum("ijk,jl->kil", frequency_response(p, f_fine, fs_hz=FS), Plant(p, FS)._to_force)
    rel = np.linalg.norm(res.at(f_fine) - h_fine, axis=(1, 2)) / np.linalg.norm(h_fine, axis=(1, 2))
    # through H^-1 (smooth): 0.1 %, noise-limited; a spline through H itself is 6 % off at the resonances
    assert np.max(rel) < 0.005, np.max(rel)


def test_pretest_measures_the_casing_noise_floor_and_its_own_information():
    res, _ = _run_pretest(1.0, 1.0)
    p = scaled_platform(seed=11)
    r = Plant(p, FS).casing_matrix
    # truth: white leg noise (ASD 3e-6 m/s^2/sqrt(Hz)) through the static reconstruction (quantisation is ~1 %)
    truth = np.diag(r @ r.T) * p.accelerometer.noise_asd_m_s2_rthz**2
    f = np.linspace(5.0, 500.0, 50)
    measured = res.noise_psd(f)
    np.testing.assert_allclose(np.median(measured, axis=1), truth, rtol=0.15)
    # the information of the pre-test per unit drive: 6 realisations x P periods x a^2, per run period
    info = res.information(np.array([100.0]), period_s=20.0)
    a = PretestParams().line_amplitude
    assert info[0] == pytest.approx(6 * 2 * a**2 * 2.0 / 20.0, rel=1e-9)
