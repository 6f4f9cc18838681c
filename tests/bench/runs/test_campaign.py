"""The in-process campaign: block-size invariance, identification that follows the hardware, Table 2 checks."""

import dataclasses

import numpy as np
import pytest

from bench.report.tables import table2
from bench.lab.executor import run_in_process
from bench.runs.setup import campaign_runs, lab_setup
from bench.config import load_config, merge

from tests.bench.short_schedules import BROADBAND_9S, CONTROLLED_BROADBAND_S, QUICK_CONTROLLER

#: Reduced: 2 s multi-sine period (0.5 Hz lines from 5 Hz), a 2 s drive start-up and 1.5 s settling, the quick
#: controller.
SHORT = {"experiments": {"duration_s": 2.5, "discard_s": 0.5, "table2": {"period_s": 2.0, "f_min_hz": 5.0, "rms_uncertainty": 0.0}},
         "controller": QUICK_CONTROLLER,
         "meter": {"drive": {"sweep_time_s": 1.0, "ring_time_s": 1.0, "settle_time_s": 1.5}}}


def _short_setup(block_size, overrides=None):
    cfg = merge(load_config(), SHORT)
    if overrides:
        cfg = merge(cfg, overrides)
    return lab_setup(cfg, block_size=block_size)


def test_table2_numbers_do_not_depend_on_block_size():
    values = []
    for block in (240, 1000, 24000):
        setup = _short_setup(block)
        spec = next(r for r in campaign_runs(setup) if r.name == "table2_4")
        t = table2(setup, [run_in_process(setup, spec)])["experiments"][0]
        values.append([t["measured_rms_rad"], t["model_rms_rad"], t["drive_frequency_hz"], t["a_z_rms_m_s2"]])
    values = np.array(values)
    np.testing.assert_allclose(values[1:], values[:1].repeat(2, axis=0), rtol=1e-9, atol=0)


def test_broadband_frf_does_not_depend_on_block_size():
    # The periodic FRF (the modes' identification: tests/bench/runs/test_modal_family.py) on a 9 s schedule,
    # controlled: the drive is the controller's (its corrections depend on the accelerometer samples only).
    frfs = []
    for block in (1000, 2400):
        setup = _short_setup(block, {"experiments": {"broadband": BROADBAND_9S}})
        spec = next(r for r in campaign_runs(setup) if r.name == "broadband")
        result = run_in_process(setup, spec)
        assert result.duration_s == CONTROLLED_BROADBAND_S
        frfs.append(result.estimate.frf)
    np.testing.assert_allclose(frfs[1].H, frfs[0].H, rtol=1e-9, atol=0)
    np.testing.assert_allclose(frfs[1].sigma_noise, frfs[0].sigma_noise, rtol=1e-7, atol=0)
    assert frfs[0].H.shape == (4, 6, 308) and np.all(np.isfinite(frfs[0].H))


def test_measured_rms_grows_in_proportion_to_the_disturbance():
    setup = _short_setup(2400, {"experiments": {"duration_s": 6.0, "discard_s": 1.0}})
    base = next(r for r in campaign_runs(setup) if r.name == "table2_4")
    out = []
    for scale in (1.0, 3.0):
        spec = dataclasses.replace(base, casing_rms=base.casing_rms * scale)
        out.append(table2(setup, [run_in_process(setup, spec)])["experiments"][0])
    # Same seeds: the vibration part scales exactly; the sensor-noise floor (~5e-4 rad) does not.
    ratio = out[1]["measured_rms_rad"] / out[0]["measured_rms_rad"]
    assert ratio == pytest.approx(3.0, rel=0.03)
    assert out[1]["model_rms_rad"] / out[0]["model_rms_rad"] == pytest.approx(3.0, rel=0.01)


def test_invalid_campaign_settings_are_named():
    from bench.config import ConfigError

    with pytest.raises(ConfigError, match="duration"):
        lab_setup(load_config(), duration_s=-1.0)
    with pytest.raises(ConfigError, match="Nyquist"):
        lab_setup(merge(load_config(), {"experiments": {"fs_hz": 1000.0}}))


@pytest.mark.slow
def test_full_campaign_meets_the_acceptance_criteria():
    from bench.lab.executor import InProcessExecutor
    from bench.lab.reproduce import run_campaign
    from bench.report.tables import campaign_tables

    cfg = load_config()
    setup = lab_setup(cfg)
    with InProcessExecutor(cfg) as ex:
        results, _ = run_campaign(setup, ex)
    t1, t2 = campaign_tables(setup, results)
    for row in t1["modes"]:
        assert row["experiment_hz"] == pytest.approx(row["as_built_hz"], rel=0.003), row
        assert row["experiment_damping_ratio"] == pytest.approx(row["as_built_damping_ratio"], rel=0.2), row
    rows = [r for r in t2["experiments"] if r["experiment"] != "floor"]
    assert [r["experiment"] for r in rows] == [1, 2, 3, 4, 5]
    # Issue 9 section 3's acceptance: the model with the measured floor within 5 % for all five, the model
    # alone within 5 % for experiments 3-5, both normalised columns within 10 % of the paper's; and
    # experiment 1 noise-limited (model about 0.2 of measured), Eq. 29's line form beside the Welch form.
    for r in rows:
        assert r["model_with_floor_rad"] == pytest.approx(r["measured_rms_rad"], rel=0.05), r
        assert r["measured_norm"] == pytest.approx(r["paper_measured_norm"], rel=0.10), r
        assert r["model_norm"] == pytest.approx(r["paper_model_norm"], rel=0.10), r
        assert r["lines_vs_welch"] == pytest.approx(1.0, abs=0.02), r
    for r in rows[2:]:
        assert r["model_rms_rad"] == pytest.approx(r["measured_rms_rad"], rel=0.05), r
    assert rows[0]["model_rms_rad"] / rows[0]["measured_rms_rad"] == pytest.approx(0.2, abs=0.05)
