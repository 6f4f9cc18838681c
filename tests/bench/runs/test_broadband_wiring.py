"""The broadband run's wiring: force source by absolute sample index, its schedule and length, the FRF
block's codec, the UFF 58 file read back with pyuff, and the estimator's FRF through the campaign."""

import numpy as np
import pyuff
import pytest

from bench.config import ConfigError, load_config, merge
from bench.nodes.frf_codec import decode_frf, encode_frf
from bench.report.uff import write_frf_uff
from bench.runs.broadband import FRF_OUTPUTS, PeriodicForces, broadband_plan
from bench.experiment_params import BroadbandParams
from bench.runs.programs import run_plan
from bench.runs.setup import campaign_runs, lab_setup, run_setup
from estimator.periodic_frf import PeriodicFrf
from meter.modal import CASING_AXES

FS = 24000.0


def _frf(total_nan=False):
    rng = np.random.default_rng(0)
    shape = (4, 6, 50)
    return PeriodicFrf(
        f_hz=25.0 + 0.5 * np.arange(50), H=rng.standard_normal(shape) + 1j * rng.standard_normal(shape),
        sigma_noise=rng.random(shape), sigma_total=np.full(shape, np.nan) if total_nan else rng.random(shape),
        u_rms=rng.random(6), n_periods=4, n_realisations=12, condition=1 + rng.random(50))


def test_default_schedule_and_run_length():
    params = BroadbandParams()
    plan = broadband_plan(params, FS)
    assert plan.period_samples == 48000 and plan.bins[0] == 50 and plan.bins[-1] == 1280
    assert params.length_s == 216.0 == plan.n_samples / FS
    setup = lab_setup(load_config(), duration_s=10.0)
    runs = {r.name: r for r in campaign_runs(setup)}
    assert run_setup(setup, runs["broadband"]).duration_s == 216.0  # open loop: the schedule alone
    assert run_setup(setup, runs["single_y"]) is setup  # the drive-off runs keep --duration
    # Controlled (the default): the controller's pre-test (36 s), quiet gap (3 s), ramp and corrections
    # (4 x 3.25 s) come first; the estimator analyses from the measurement segment on.
    bb_setup, bb_spec = run_plan(setup, runs["broadband"])
    assert bb_spec.analysis_start == 52 * 24000
    assert bb_setup.duration_s == 216.0 + 52.0
    # Table 2 (controlled): the measured part is at least the noise-limited record (177 s), rounded up to
    # whole 19 s periods, however short --duration is.
    t2_setup, t2_spec = run_plan(setup, runs["table2_1"])
    assert t2_spec.measured_periods == 10
    assert round(t2_setup.duration_s * 24000) - t2_spec.analysis_start == 10 * 19 * 24000


def test_period_must_be_whole_samples():
    with pytest.raises(ConfigError, match="period_s"):
        lab_setup(merge(load_config(), {"experiments": {"broadband": {"period_s": 1.00001}}}))


def test_periodic_forces_do_not_depend_on_the_block_split():
    params = BroadbandParams(period_s=0.01, f_min_hz=100.0, f_max_hz=1000.0, n_realisations=6,
                             transient_periods=1, periods_per_realisation=2, analysis_band_hz=(200.0, 900.0))
    whole = PeriodicForces(params, FS).next(int(params.length_s * FS))
    src = PeriodicForces(params, FS)
    parts = np.hstack([src.next(n) for n in (1, 239, 1000, 3, int(params.length_s * FS) - 1243)])
    np.testing.assert_array_equal(whole, parts)
    n = 240  # period: periodic within a realisation, new phases at its boundary
    np.testing.assert_array_equal(whole[:, :n], whole[:, n:2 * n])
    assert not np.allclose(whole[:, :n], whole[:, 3 * n:4 * n])
    np.testing.assert_allclose(np.sqrt(np.mean(whole[:, :n] ** 2, axis=1)), params.force_rms, rtol=1e-12)


@pytest.mark.parametrize("total_nan", [False, True])
def test_frf_block_round_trips_bit_exactly(total_nan):
    frf = _frf(total_nan)
    run_id, back, inputs, outputs = decode_frf(encode_frf(frf, "r1", CASING_AXES, FRF_OUTPUTS))
    assert (run_id, inputs, outputs) == ("r1", CASING_AXES, FRF_OUTPUTS)
    for name in ("f_hz", "H", "sigma_noise", "sigma_total", "u_rms", "condition"):
        np.testing.assert_array_equal(getattr(back, name), getattr(frf, name))
    assert (back.n_periods, back.n_realisations) == (4, 12)


def test_uff58_file_reads_back_with_pyuff(tmp_path):
    frf = _frf()
    path = write_frf_uff(frf, tmp_path / "frf.uff")
    sets = pyuff.UFF(str(path)).read_sets()
    assert len(sets) == 24
    for s in sets:
        assert s["type"] == 58 and s["func_type"] == 4
        o, i = FRF_OUTPUTS.index(s["rsp_ent_name"]), CASING_AXES.index(s["ref_ent_name"])
        assert s["ref_dir"] == i + 1
        np.testing.assert_allclose(s["x"], frf.f_hz, rtol=1e-12)
        np.testing.assert_allclose(s["data"], frf.H[o, i], rtol=1e-10)
