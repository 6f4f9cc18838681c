"""End to end: periodic multi-sines through a 6-input / 4-output tube model -> periodic FRF -> pLSCF ->
classification and matching to Table 1's modes (the lead's use, without the bench)."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.mode_matching import MatchingParams, NominalMode, match_modes
from estimator.multisine import orthogonal_multisine
from estimator.periodic_frf import PeriodicFrfEstimator, PeriodicFrfParams
from estimator.polymax import PolymaxParams, polymax
from meter.paper_data import CASING_AXES, F_DIS, Y_ACT_ROW, Y_COR_ROW
from tests.estimator.modal_models import poles_of, simulate_periodic_modal

TABLE1_HZ = np.array([42.2, 61.1, 88.3, 183.0, 193.0, 238.0, 335.0, 500.0])
TYPES = ("coriolis", "in-plane", "actuation", "coriolis", "in-plane", "in-plane", "actuation", "coriolis")
NOMINAL = tuple(NominalMode(f"mode {k + 1}", t, f) for k, (t, f) in enumerate(zip(TYPES, TABLE1_HZ, strict=True)))
OUTPUTS = ("y_act", "y_cor", "s1", "s2")
FS = 2000.0
N = 4000  # 2 s periods: 0.5 Hz lines
BINS = np.arange(50, 1281)  # 25 - 640 Hz
BAND = (30.0, 620.0)
#: input RMS levels [m/s^2 for a, rad/s^2 for alpha]
U_LEVEL = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])
#: as-built sensors (bench defaults [meter.as_built]): gain mismatch and in-plane crosstalk [m]
EPS = 0.015
XT_ACT = np.array([0.0, 1.0, 0.0, 0.0, 0.3, 0.3, 0.0, 0.0])
XT_COR = np.array([0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def output_rows() -> np.ndarray:
    """Rows (4, 8) of [y_act, y_cor, s1, s2] on the modal coordinates, with the as-built sensors."""
    s1 = (1 + EPS / 2) * (Y_COR_ROW + XT_COR + Y_ACT_ROW + XT_ACT)
    s2 = (1 - EPS / 2) * (Y_COR_ROW + XT_COR - Y_ACT_ROW - XT_ACT)
    return np.vstack([(s1 - s2) / 2, (s1 + s2) / 2, s1, s2])


def instrument(seed: int, f_dis: np.ndarray = F_DIS):
    """Poles and rank-one residue factors of a random as-built instrument (Table 1 +-12 %, zeta 0.001-0.005)."""
    rng = np.random.default_rng(seed)
    fn = TABLE1_HZ * rng.uniform(0.88, 1.12, 8)
    zeta = rng.uniform(0.001, 0.005, 8)
    lam = poles_of(fn, zeta)
    # q'' + 2 zeta w q' + w^2 q = -F_dis a0, y = C q: residue -C[:, n] F_n^T / (2 j Im lambda)
    psi = -output_rows().T / (2j * lam.imag)[:, None]
    return rng, fn, zeta, lam, psi, np.asarray(f_dis, dtype=float)


def identify(seed: int, noise: float, f_dis: np.ndarray = F_DIS):
    rng, fn, zeta, lam, psi, ell = instrument(seed, f_dis)
    params = PeriodicFrfParams(n_realisations=7, transient_periods=0, periods_per_realisation=4)
    x = orthogonal_multisine(6, N, BINS, params.n_realisations, rng) * U_LEVEL[None, :, None]
    u, y = simulate_periodic_modal(lam, psi, ell, FS, x, params.periods_per_realisation)
    u = u + noise * U_LEVEL[:, None] * rng.standard_normal(u.shape)
    y = y + noise * np.std(y, axis=1, keepdims=True) * rng.standard_normal(y.shape)
    est = PeriodicFrfEstimator(params, FS, N, BINS, n_in=6, n_out=4)
    for k in range(0, u.shape[1], 7919):  # blocks that are not whole periods
        est.process(u[:, k:k + 7919], y[:, k:k + 7919])
    frf = est.result()
    # sigma_noise: R(P - 1) = 21 degrees of freedom per line; sigma_total has only R - n_in = 1 here
    result = polymax(frf.f_hz, frf.H, BAND, PolymaxParams(), sigma=frf.sigma_noise)
    reports, classes = match_modes(result.poles, frf.u_rms, OUTPUTS, CASING_AXES, NOMINAL, MatchingParams())
    return fn, zeta, reports, classes, result


def check(reports, fn, zeta, f_tol=3e-3, z_tol=0.2):
    for r, f_true, z_true in zip(reports, fn, zeta, strict=True):
        assert r.identified, f"{r.label}: {r.reason}"
        assert abs(r.frequency_hz / f_true - 1) < f_tol, (r.label, r.frequency_hz, f_true)
        assert abs(r.damping_ratio / z_true - 1) < z_tol, (r.label, r.damping_ratio, z_true)
        assert r.frequency_std_hz > 0 and r.damping_std > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_as_built_instrument_all_eight_modes(seed):
    fn, zeta, reports, _, _ = identify(seed, noise=1e-3)
    check(reports, fn, zeta, f_tol=1e-4, z_tol=0.05)


def test_absent_actuation_mode_is_not_identified():
    f_dis = F_DIS.copy()
    f_dis[6] = 0.0  # mode 7 (second actuation mode) is not excited
    fn, zeta, reports, _, _ = identify(2, noise=1e-3, f_dis=f_dis)
    assert not reports[6].identified and reports[6].pole_index == -1
    assert "no stable pole of type actuation left" in reports[6].reason
    keep = [k for k in range(8) if k != 6]
    check([reports[k] for k in keep], fn[keep], zeta[keep], f_tol=1e-4, z_tol=0.05)


@pytest.mark.slow
def test_campaign_of_twenty_instruments():
    """The issue's acceptance: 20 seeded instruments, all eight modes within 0.3 % and damping within 20 %."""
    worst_f, worst_z = 0.0, 0.0
    for seed in range(100, 120):
        fn, zeta, reports, _, _ = identify(seed, noise=1e-3)
        check(reports, fn, zeta)
        worst_f = max(worst_f, max(abs(r.frequency_hz / f - 1) for r, f in zip(reports, fn, strict=True)))
        worst_z = max(worst_z, max(abs(r.damping_ratio / z - 1) for r, z in zip(reports, zeta, strict=True)))
    print(f"worst frequency error {worst_f:.2e}, worst damping error {worst_z:.2e}")
