"""Runs under the closed-loop controller, in process: what the estimator measures over the controller's
measurement segment, the segment itself, and the open-loop programs' drive (static transformation)."""

import numpy as np
import pytest

from bench.config import load_config, merge
from bench.lab.executor import run_in_process
from bench.runs.programs import OpenLoopProgram, run_plan, table2_spec
from bench.runs.setup import Excitation, campaign_runs, force_source, lab_setup
from meter.modal import CASING_AXES
from stewart.linear import current_to_force_command, force_to_current
from stewart.params import PlatformParams
from tests.bench.short_schedules import QUICK_CONTROLLER
from vibration_control import LineGrid

#: Table 2 under the controller (the default) on a coarse grid (0.5 Hz lines 5-550 Hz, two measured periods).
TABLE2_CONTROLLED = {"experiments": {"duration_s": 4.0, "table2": {"period_s": 2.0, "f_min_hz": 5.0, "rms_uncertainty": 0.0}},
                     "controller": QUICK_CONTROLLER}


def _casing_rms(result, f_lo=4.0, f_hi=560.0):
    cs = result.estimate.spectrum
    df = cs.f_hz[1] - cs.f_hz[0]
    band = (cs.f_hz >= f_lo) & (cs.f_hz <= f_hi)
    return np.array([np.sqrt(np.sum(cs.psd(a)[band]) * df) for a in CASING_AXES])


def test_controlled_table2_run_reaches_its_casing_targets_over_the_measured_periods():
    setup = lab_setup(merge(load_config(), TABLE2_CONTROLLED))
    spec = next(r for r in campaign_runs(setup) if r.name == "table2_4")
    assert spec.excitation is Excitation.CONTROLLED and spec.force_rms is None  # no force shaping
    run_setup, planned = run_plan(setup, spec)
    result = run_in_process(setup, spec)
    schedule, accuracy = result.control["schedule"], result.control["accuracy"]
    assert planned.analysis_start == schedule["measurement"] > 0
    assert result.n_samples == schedule["end"] == int(round(run_setup.duration_s * setup.fs_hz))
    # The estimator analysed the measured periods only: Delta-phi from the measurement segment on.
    d = setup.demodulator.output_decimation
    assert result.estimate.n_delta_phi == -(-(schedule["end"] - schedule["measurement"]) // d)
    # What the estimator measured (Welch of the reconstructed casing accelerations) against the targets.
    ratio_db = 20 * np.log10(_casing_rms(result) / spec.casing_rms)
    assert np.all(np.abs(ratio_db) < 0.5), ratio_db
    assert accuracy["within_tolerance"], accuracy
    assert all(v["rms_error_db"] < 1.0 for v in accuracy["directions"].values()), accuracy


def test_table2_spec_scales_each_shape_to_its_rms_on_the_grid():
    setup = lab_setup(load_config())
    grid = LineGrid.spanning(setup.fs_hz, 0.5, 1.0, 550.0)  # any grid
    rms = np.array([0.01, 0.02, 0.03, 0.1, 0.2, 0.3])
    spec = table2_spec(setup.experiments.table2_control.spec, grid, rms)
    got = np.sqrt(np.sum(spec.psd(grid.f_hz), axis=1) * grid.df_hz)
    np.testing.assert_allclose(got, rms, rtol=1e-12)
    assert [d.rms_limit for d in spec.directions] == [1.0] * 3 + [5.0] * 3


def test_the_static_output_transformation_inverts_the_coil_mapping():
    p = PlatformParams()
    np.testing.assert_allclose(current_to_force_command(p) @ force_to_current(p), np.eye(6), atol=1e-12)


@pytest.mark.parametrize("lead", [240, 1000, 24000])
def test_an_open_loop_program_gives_the_same_drive_whatever_its_lead_and_blocks(lead):
    setup = lab_setup(load_config(), duration_s=4.0)
    spec = next(r for r in campaign_runs(setup) if r.name == "single_y")
    n = int(setup.fs_hz)
    whole = force_to_current(setup.platform) @ force_source(setup, spec)[0].next(n)
    prog = OpenLoopProgram(force_source(setup, spec)[0], force_to_current(setup.platform), n, lead)
    parts, observed = [], 0
    while observed < n:
        d = prog.drive_ready()
        assert prog.emitted - observed <= lead  # never further ahead than its lead
        parts.append(d)
        step = min(lead, prog.emitted - observed)
        prog.observe(np.zeros((6, step)))
        observed += step
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    assert prog.drive_ready().shape == (6, 0) and prog.accuracy() is None
