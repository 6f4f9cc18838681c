"""Table 1's modal identification through the campaign's broadband run: a seeded family of as-built
instruments (every frequency within +-12 % of Table 1's experiment column, every damping ratio in
0.001-0.005), the FEM hardware, and the issue's example instrument (mode 6 at 245 Hz)."""

import numpy as np
import pytest

from bench.config import load_config, merge
from bench.lab.instrument_family import draw_instruments, identify_instrument
from bench.runs.models import nominal_model
from meter import paper_data

SEED = 2026
F_TOL, ZETA_TOL = 0.003, 0.20


def _check(out, f_tol, zeta_tol):
    for row, fe, ze in zip(out["rows"], out["f_err"], out["zeta_err"], strict=True):
        assert row["identified"], row
        assert fe < f_tol, (row, fe)
        assert ze < zeta_tol, (row, ze)


def test_issue_example_instrument_mode6_at_245hz():
    truth = np.array([41.0, 62.5, 90.0, 180.0, 197.0, 245.0, 330.0, 510.0])
    out = identify_instrument(load_config(), truth, np.full(8, 0.002))
    assert out["rows"][5]["experiment_hz"] == pytest.approx(245.0, rel=0.003)
    _check(out, F_TOL, ZETA_TOL)


@pytest.mark.parametrize("k", range(3))
def test_family_fast_variant_first_3_instruments(k):
    # The first 3 of the slow test's 20, on the campaign's default broadband run (216 s, ~30 s wall each).
    f, zeta = draw_instruments(paper_data.TABLE1_EXPERIMENT_HZ, 3, SEED)[k]
    _check(identify_instrument(load_config(), f, zeta), F_TOL, ZETA_TOL)


def _family(cfg, base_hz, n=20):
    worst_f, worst_z = [], []
    for k, (f, zeta) in enumerate(draw_instruments(base_hz, n, SEED)):
        out = identify_instrument(cfg, f, zeta)
        print(f"instrument {k}: run {out['run_s']:g} s, max f err {100 * out['f_err'].max():.4f} %, "
              f"max zeta err {100 * out['zeta_err'].max():.2f} %, wall {out['wall_s']:.0f} s", flush=True)
        worst_f.append(out["f_err"].max())
        worst_z.append(out["zeta_err"].max())
        _check(out, F_TOL, ZETA_TOL)
    print(f"worst f {100 * max(worst_f):.4f} %, median {100 * np.median(worst_f):.4f} %; worst zeta "
          f"{100 * max(worst_z):.2f} %, median {100 * np.median(worst_z):.2f} %")


@pytest.mark.slow
def test_family_of_20_instruments_default_broadband_run():
    _family(load_config(), paper_data.TABLE1_EXPERIMENT_HZ)


@pytest.mark.slow
def test_family_of_20_fem_instruments_against_the_fem_frequencies():
    cfg = merge(load_config(), {"meter": {"hardware_model": "fem"}})
    _family(cfg, nominal_model(cfg, "fem").frequencies_hz)
