"""``bench reproduce`` end to end (short runs, in process): every output file, table schemas, run.rrd."""

import json

import pytest
import pyuff
import rerun.chunk as rc

from bench.config import load_config, merge
from bench.lab.reproduce import reproduce

from tests.bench.short_schedules import BROADBAND_9S, CONTROLLED_BROADBAND_S, QUICK_CONTROLLER

SHORT = {"experiments": {"discard_s": 0.5, "broadband": BROADBAND_9S, "table2": {"period_s": 2.0, "f_min_hz": 5.0, "rms_uncertainty": 0.0}},
         "controller": QUICK_CONTROLLER,
         "meter": {"drive": {"sweep_time_s": 1.0, "ring_time_s": 1.0, "settle_time_s": 1.5}},
         "analysis": {"transmissibility": {"n_points": 2000}}}
DURATION_S = 2.5  # given as --duration would give it: config.toml must say so


@pytest.fixture(scope="module")
def outcome(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return out, reproduce(merge(load_config(), SHORT), out, DURATION_S, progress=False, in_process=True)


def test_writes_tables_figures_report_config_and_recording(outcome):
    out, _ = outcome
    for name in ("table1", "table2"):
        for ext in ("json", "md", "csv"):
            assert (out / f"{name}.{ext}").stat().st_size > 0
    for fig in ("fig5_transmissibility", "fig6_phase_transmissibility", "fig8_transmissibility_measured",
                "fig9_psd_estimates", "fig10_disturbance_psds", "fig11b_origin_shift"):
        assert (out / f"{fig}.png").exists() and (out / f"{fig}.csv").exists()
        assert f"{fig}.png" in (out / "report.md").read_text()
    written = (out / "config.toml").read_text()
    assert load_config(out / "config.toml") == merge(load_config(), {**SHORT, "experiments": {
        **SHORT["experiments"], "duration_s": DURATION_S}})
    assert "duration_s = 2.5  # [s]" in written  # documented: the unit beside the key
    assert "stabilisation_diagram.png" in (out / "report.md").read_text()
    assert (out / "stabilisation_diagram.png").exists() and (out / "stabilisation_diagram.csv").exists()
    sets = pyuff.UFF(str(out / "broadband_frf.uff")).read_sets()
    assert len(sets) == 24 and sets[0]["func_type"] == 4 and sets[0]["x"].size == 308
    # The controlled broadband run's accuracy, as the controller measured it, with its schedule.
    report = (out / "report.md").read_text()
    assert "## Shaker control" in report and "Run `broadband`: pre-test 9 s, measurement from 12 s of 21 s" in report
    assert report.count("| theta_z | ") == 6  # the controlled runs: broadband and the five of Table 2


def test_table_schemas(outcome):
    out, _ = outcome
    t1 = json.loads((out / "table1.json").read_text())
    assert [m["mode"] for m in t1["modes"]] == list(range(1, 9))
    for m in t1["modes"]:
        assert {"mode", "description", "type", "paper_model_hz", "paper_experiment_hz", "model_hz", "identified",
                "experiment_hz", "experiment_std_hz", "experiment_damping_ratio", "experiment_damping_std",
                "participation", "reason", "as_built_hz", "as_built_damping_ratio"} <= set(m)
        assert m["identified"] == (m["reason"] is None) == (m["experiment_hz"] is not None)
    assert t1["frf"]["run_length_s"] == CONTROLLED_BROADBAND_S  # the controller's pre-test, ramp, then 9 s
    t2 = json.loads((out / "table2.json").read_text())
    assert [e["experiment"] for e in t2["experiments"]] == [1, 2, 3, 4, 5, "floor"]
    floor = t2["noise_floor_rad"]
    for e in t2["experiments"]:
        assert {"experiment", "a_z_rms_m_s2", "measured_rms_rad", "measured_rms_u", "model_rms_rad",
                "model_with_floor_rad", "model_lines_rms_rad", "lines_vs_welch", "run_length_s", "measured_norm", "model_norm",
                "paper_measured_norm", "paper_model_norm"} <= set(e)
        assert e["model_with_floor_rad"] == pytest.approx((e["model_rms_rad"] ** 2 + floor**2) ** 0.5)
    # The noise floor: 3.5 s start-up and settling + one 2 s period; the controlled runs also have the
    # controller's pre-test, quiet gap and ramp before their measured period.
    assert t2["experiments"][-1]["run_length_s"] == 5.5
    assert all(e["run_length_s"] > 9.0 + 2.0 for e in t2["experiments"][:-1])
    assert t2["experiments"][-1]["measured_rms_rad"] == floor
    # One measured period per run: no batch scatter to estimate the RMS's random error from.
    assert all(e["measured_rms_u"] is None for e in t2["experiments"])
    assert t2["line_grid"]["period_s"] == 2.0
    assert t2["experiments"][0]["measured_norm"] == 1.0


def test_run_rrd_holds_signals_and_spectra(outcome, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))  # no Rerun analytics files in the user's home
    out, _ = outcome
    paths = {c.entity_path for c in rc.RrdReader(out / "run.rrd").stream().to_chunks()}
    for entity in ("/signals/controller/drive", "/signals/legs", "/signals/casing/linear", "/signals/meter/sensors",
                   "/signals/meter/phase",
                   "/spectra/psd/casing/estimate", "/spectra/tf/y_cor_a_y/model", "/bench/events"):
        assert entity in paths, (entity, sorted(paths))
