"""pLSCF / PolyMAX: poles of random modal models, a close pair, an absent mode, the diagram, LSFD."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from estimator.lsfd import lsfd
from estimator.polymax import PolymaxParams, polymax
from tests.estimator.modal_models import add_noise, modal_frf, poles_of, random_residues

TABLE1_HZ = np.array([42.2, 61.1, 88.3, 183.0, 193.0, 238.0, 335.0, 500.0])
F = np.arange(25.0, 650.0, 0.5)
BAND = (30.0, 620.0)
N_OUT, N_IN = 4, 6


def random_model(seed: int, fn: np.ndarray | None = None):
    rng = np.random.default_rng(seed)
    if fn is None:
        fn = np.sort(rng.uniform(30.0, 600.0, 8))
        while np.min(np.diff(fn) / fn[1:]) < 0.03:  # keep the random modes apart (the pair test is separate)
            fn = np.sort(rng.uniform(30.0, 600.0, 8))
    zeta = rng.uniform(0.001, 0.005, fn.size)
    lam = poles_of(fn, zeta)
    return rng, fn, zeta, lam, random_residues(rng, lam, N_OUT, N_IN)


def errors(result, fn, zeta):
    f_id = np.array([p.frequency_hz for p in result.poles])
    z_id = np.array([p.damping_ratio for p in result.poles])
    assert f_id.size == fn.size, f"identified {np.round(f_id, 2)} for {np.round(fn, 2)}"
    return np.abs(f_id / fn - 1), np.abs(z_id / zeta - 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noise_free_random_models(seed):
    _, fn, zeta, lam, res = random_model(seed)
    result = polymax(F, modal_frf(F, lam, res), BAND, PolymaxParams())
    df, dz = errors(result, fn, zeta)
    assert df.max() < 1e-5 and dz.max() < 1e-3
    assert all(p.refined and not p.unresolved for p in result.poles)
    # LSFD residues of the true poles are the true residues
    for p, r in zip(result.poles, res, strict=True):
        assert np.max(np.abs(p.residue - r)) < 1e-3 * np.max(np.abs(r))


@pytest.mark.parametrize("seed", [3, 4])
def test_low_noise_random_models(seed):
    rng, fn, zeta, lam, res = random_model(seed)
    h, sigma = add_noise(rng, modal_frf(F, lam, res), 1e-3)
    result = polymax(F, h, BAND, PolymaxParams(), sigma=sigma)
    df, dz = errors(result, fn, zeta)
    assert df.max() < 1e-3 and dz.max() < 0.05
    # the formal uncertainties describe the errors (within a generous factor)
    f_std = np.array([p.frequency_std_hz for p in result.poles])
    z_std = np.array([p.damping_std for p in result.poles])
    assert np.all(df * fn < 5 * f_std) and np.all(dz * zeta < 5 * z_std)


def test_table1_like_spacing_with_noise_and_without_refinement():
    rng, fn, zeta, lam, res = random_model(5, fn=TABLE1_HZ)
    h, sigma = add_noise(rng, modal_frf(F, lam, res), 3e-3)
    refined = polymax(F, h, BAND, PolymaxParams(), sigma=sigma)
    df, dz = errors(refined, fn, zeta)
    assert df.max() < 1e-3 and dz.max() < 0.05
    plain = polymax(F, h, BAND, PolymaxParams(refine=False), sigma=sigma)
    df0, _ = errors(plain, fn, zeta)
    assert df0.max() < 1e-3  # the pLSCF frequencies alone are already good
    assert not any(p.refined for p in plain.poles)


def test_close_pair_is_resolved():
    fn = np.array([183.0, 193.0])
    rng = np.random.default_rng(6)
    zeta = np.array([0.005, 0.005])
    lam = poles_of(fn, zeta)
    res = random_residues(rng, lam, N_OUT, N_IN)
    f = np.arange(150.0, 230.0, 0.25)
    h, sigma = add_noise(rng, modal_frf(f, lam, res), 1e-3)
    result = polymax(f, h, (155.0, 225.0), PolymaxParams(), sigma=sigma)
    df, dz = errors(result, fn, zeta)
    assert df.max() < 1e-3 and dz.max() < 0.05
    assert not any(p.unresolved for p in result.poles)


def test_absent_mode_is_not_replaced():
    _, fn, zeta, lam, res = random_model(7, fn=TABLE1_HZ)
    res[4] = 0.0  # the 193 Hz mode is not in the data
    rng = np.random.default_rng(8)
    h, sigma = add_noise(rng, modal_frf(F, lam, res), 1e-3)
    result = polymax(F, h, BAND, PolymaxParams(), sigma=sigma)
    keep = np.arange(8) != 4
    df, dz = errors(result, fn[keep], zeta[keep])
    assert df.max() < 1e-3 and dz.max() < 0.05
    assert not any(abs(p.frequency_hz - 193.0) < 5.0 for p in result.poles)


def test_stabilisation_diagram():
    _, fn, zeta, lam, res = random_model(0)
    params = PolymaxParams(max_order=12, min_stable_orders=4)
    result = polymax(F, modal_frf(F, lam, res), BAND, params)
    d = result.diagram
    assert d.orders == tuple(range(1, 13))
    for i in range(len(d.orders)):
        n = d.f_hz[i].size
        assert d.zeta[i].shape == (n,) and d.participation[i].shape == (N_IN, n)
        assert d.stable(i).shape == (n,) and d.selected[i].shape == (n,)
        assert np.all((d.f_hz[i] >= BAND[0]) & (d.f_hz[i] <= BAND[1]))
    assert not np.any(d.stable(0))
    # every selected mode is marked on the diagram at its orders
    for k, p in enumerate(result.poles):
        marked = [d.orders[i] for i in range(len(d.orders)) if np.any(d.selected[i] == k)]
        assert tuple(marked) == p.orders and len(marked) >= params.min_stable_orders


def test_lsfd_recovers_residues_and_residuals():
    rng, fn, zeta, lam, res = random_model(9)
    ur = rng.standard_normal((N_OUT, N_IN)) * 1e-2
    h = modal_frf(F, lam, res) + ur[:, :, None]
    r_est, r_std, ur_est, lr_est, err = lsfd(F, h, lam)
    assert r_std.shape == r_est.shape and np.all(r_std < 1e-8 * np.max(np.abs(res)))
    assert np.max(np.abs(r_est - res)) < 1e-8 * np.max(np.abs(res))
    assert np.max(np.abs(ur_est - ur)) < 1e-8 and np.max(np.abs(lr_est)) < 1e-3
    assert err.max() < 1e-10


def test_params_validation():
    with pytest.raises(ValueError, match="max_order"):
        PolymaxParams(max_order=1)
    with pytest.raises(ValueError, match="min_stable_orders"):
        PolymaxParams(max_order=8, min_stable_orders=9)
    with pytest.raises(ValueError, match="mac_min"):
        dataclasses.replace(PolymaxParams(), mac_min=1.5)
    with pytest.raises(ValueError, match="refine"):
        PolymaxParams(refine=1)
    with pytest.raises(ValueError, match="band_hz"):
        polymax(F, np.zeros((1, 1, F.size)), (100.0, 50.0), PolymaxParams())
