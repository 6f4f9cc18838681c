"""Table 2 as the paper ran it: the line grid from the nominal model, whole periods, the noise floor,
per-run noise, and Eq. 29's line form against its Welch form on a simulated run."""

import dataclasses

import numpy as np
import pytest

from bench.config import ConfigError, load_config, merge
from bench.experiment_params import Table2Params
from bench.lab.executor import run_in_process
from bench.report.tables import table2
from bench.runs.programs import run_plan
from bench.runs.setup import RunKind, campaign_runs, lab_setup, run_setup
from bench.runs.table2 import design_line_grid
from meter.drive import DriveParams

FS = 24000.0
#: The drive's default start-up (4 s sweep + 4 s ring-down) and settling (3 s).
DRIVE_DISCARD_S = 11.0


def test_line_grid_is_designed_from_the_nominal_model():
    setup = lab_setup(load_config())
    g = setup.table2_grid
    # The nominal Coriolis mode: 2 x 0.002 x 39.7 Hz = 0.159 Hz; 3 lines need T >= 18.9 s -> 19 s.
    assert g.narrowest_mode == 1
    assert g.narrowest_bandwidth_hz == pytest.approx(2 * 0.002 * 39.7)
    assert g.period_s == 19.0 and g.lines_per_bandwidth >= 3.0
    f = g.frequencies_hz()
    assert f[0] == 1.0 and f[-1] == pytest.approx(550.0) and f.size == 549 * 19 + 1
    # The design follows the model it is given, not the hardware: a model with half the damping needs
    # twice the period; the as-built tube (42.2 Hz) plays no part.
    half = dataclasses.replace(setup.nominal, damping_ratios=setup.nominal.damping_ratios / 2)
    assert design_line_grid(setup.experiments.table2, half).period_s == 38.0
    other = lab_setup(merge(load_config(), {"meter": {"as_built": {"damping_ratios": [0.001] * 8}}}))
    assert other.table2_grid == g


def test_grid_settings_are_checked():
    with pytest.raises(ConfigError, match="f_min_hz"):
        lab_setup(merge(load_config(), {"experiments": {"table2": {"period_s": 1.0, "f_min_hz": 1.5}}}))
    with pytest.raises(ValueError, match="f_max_hz"):
        Table2Params(f_min_hz=10.0, f_max_hz=5.0)
    with pytest.raises(ValueError, match="lines_per_bandwidth"):
        Table2Params(lines_per_bandwidth=0.0)


#: (duration_s, rms_uncertainty, periods). With rms_uncertainty = 0 the length after the start-up is rounded
#: up; by default (0.015) at least 177 s are measured (B_s = 6.28 Hz of the 3rd-order 5 Hz Butterworth),
#: 10 periods, and a longer duration measures longer.
LENGTHS = [(5.0, 0.0, 1), (30.0, 0.0, 1), (49.0, 0.0, 2), (60.0, 0.0, 3), (68.0, 0.0, 3),
           (5.0, 0.015, 10), (60.0, 0.015, 10), (201.0, 0.015, 10), (220.0, 0.015, 11), (60.0, 0.03, 3)]


@pytest.mark.parametrize(("duration_s", "uncertainty", "periods"), LENGTHS)
def test_table2_runs_measure_whole_periods_after_the_start_up(duration_s, uncertainty, periods):
    setup = lab_setup(merge(load_config(), {"experiments": {"table2": {"rms_uncertainty": uncertainty}}}),
                      duration_s=duration_s)
    for spec in campaign_runs(setup):
        rs = run_setup(setup, spec)
        if spec.kind is RunKind.TABLE2:  # controlled: the controller's schedule, then the measured periods
            planned_setup, planned = run_plan(setup, spec)
            assert planned.measured_periods == periods
            assert round(planned_setup.duration_s * FS) - planned.analysis_start == 19 * FS * periods
            assert run_plan(planned_setup, planned) == (planned_setup, planned)  # the nodes get the same plan
        if spec.kind is RunKind.NOISE_FLOOR:
            # Rounded up: a --duration shorter than a period still measures one whole period.
            assert rs.discard_samples == DRIVE_DISCARD_S * FS
            assert rs.duration_s == DRIVE_DISCARD_S + 19.0 * periods
            assert run_setup(rs, spec).duration_s == rs.duration_s  # idempotent (the nodes apply it again)


def test_the_noise_limited_record_follows_the_low_pass():
    # A 3rd-order Butterworth has B_s = (int G)^2 / int G^2 = (pi fc / 3)^2 / (5 pi fc / 18) = 2 pi fc / 5
    # (analog closed form; the 24 kHz digital filter agrees to 1e-4). Twice the cut-off: half the record;
    # 3 % instead of 1.5 %: a quarter.
    base = lab_setup(load_config()).table2_min_measured_s
    assert base == pytest.approx(1 / (4 * 0.015**2 * (2 * np.pi * 5.0 / 5)), rel=1e-4)
    wide = lab_setup(merge(load_config(), {"meter": {"lowpass": {"cutoff_hz": 10.0}}})).table2_min_measured_s
    assert wide == pytest.approx(base / 2, rel=1e-4)
    loose = lab_setup(merge(load_config(), {"experiments": {"table2": {"rms_uncertainty": 0.03}}}))
    assert loose.table2_min_measured_s == pytest.approx(base / 4, rel=1e-9)
    with pytest.raises(ConfigError, match="rms_uncertainty"):
        lab_setup(merge(load_config(), {"experiments": {"table2": {"rms_uncertainty": 1.5}}}))


def test_noise_floor_run_and_own_noise_per_run():
    runs = campaign_runs(lab_setup(load_config()))
    floor = [r for r in runs if r.kind is RunKind.NOISE_FLOOR]
    assert len(floor) == 1
    assert floor[0].drive_on and np.all(floor[0].force_rms == 0)
    drive_on = [r for r in runs if r.drive_on]
    assert len({r.seed for r in drive_on}) == len(drive_on) == 6  # a noise realisation each
    assert all(r.excitation == "controlled" for r in runs if r.kind is RunKind.TABLE2)


def test_drive_start_up_sets_the_discard():
    cfg = merge(load_config(), {"meter": {"drive": {"sweep_time_s": 2.0, "ring_time_s": 3.0, "settle_time_s": 2.0}}})
    setup = lab_setup(cfg, duration_s=10.0)
    assert setup.drive_on_discard_samples == 7 * FS
    assert DriveParams().startup == "sweep"


SHORT_RUN = {"experiments": {"discard_s": 0.5, "table2": {"f_max_hz": 120.0, "rms_uncertainty": 0.0}},
             "meter": {"drive": {"sweep_time_s": 1.0, "ring_time_s": 1.0, "settle_time_s": 1.5}}}


@pytest.fixture(scope="module")
def short_table2():
    """Experiment 4 (controlled) and the noise floor, one 19 s period each (the floor after a 3.5 s
    start-up), lines 1-120 Hz (the Coriolis mode, 42 Hz, inside; the drive at 88 Hz)."""
    cfg = merge(load_config(), SHORT_RUN)
    setup = lab_setup(cfg, duration_s=2.0)
    runs = {r.name: r for r in campaign_runs(setup)}
    results = [run_in_process(setup, runs[n]) for n in ("table2_4", "table2_floor")]
    return setup, results


def test_line_form_agrees_with_the_welch_form(short_table2):
    setup, (exp4, floor) = short_table2
    # Controlled: the controller's pre-test, ramp and corrections, then one measured 19 s period.
    sch = exp4.control["schedule"]
    assert exp4.duration_s * FS == sch["end"] and sch["end"] - sch["measurement"] == 19 * FS
    assert exp4.estimate.lines.n_periods == 1 and floor.duration_s == 3.5 + 19.0
    row = table2(setup, [exp4], floor)["experiments"][0]
    # Three lines per half-power bandwidth: the line sum and the Welch integral agree to ~1 % (the full
    # campaign: 0.992 ... 1.006); 2 % stated.
    assert row["lines_vs_welch"] == pytest.approx(1.0, abs=0.02)
    assert row["model_lines_rms_rad"] == pytest.approx(row["model_rms_rad"], rel=0.02)


def test_noise_floor_row_and_model_with_floor(short_table2):
    setup, (exp4, floor) = short_table2
    t = table2(setup, [exp4], floor)
    rows = {r["experiment"]: r for r in t["experiments"]}
    f = floor.estimate.delta_phi_rms_rad
    assert t["noise_floor_rad"] == f and rows["floor"]["measured_rms_rad"] == f
    for r in rows.values():
        assert r["model_with_floor_rad"] == pytest.approx(np.hypot(r["model_rms_rad"], f), rel=1e-12)
    # A quiet platform: the floor is the sensors' phase noise, sigma^2 = 4 N B / A^2 (B ~ the 5 Hz
    # low-pass's noise bandwidth), far above what Eq. 29 gives for the accelerometers' noise alone.
    n = setup.sensors.noise_asd_m_per_rthz ** 2
    a = setup.drive.amplitude_m
    assert f == pytest.approx(np.sqrt(4 * n * 5.0 / a**2), rel=0.25)
    assert rows["floor"]["model_rms_rad"] < 0.1 * f
    assert t["line_grid"]["period_s"] == 19.0 and t["discard_s"] == 3.5


def test_a_drive_that_finds_no_resonance_fails_the_run_naming_it():
    from bench.lab.executor import RunIncomplete

    cfg = merge(merge(load_config(), SHORT_RUN), {"meter": {"drive": {"search_half_width": 0.01}}})
    setup = lab_setup(cfg, duration_s=2.0)
    spec = next(r for r in campaign_runs(setup) if r.name == "table2_1")
    # 87.0 Hz (1 +- 1 %) misses the built tube's 88.3 Hz.
    with pytest.raises(RunIncomplete, match=r"node meter: .*drive start-up: no resonance .* search range"):
        run_in_process(setup, spec)
