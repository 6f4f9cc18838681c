"""A controlled single-direction run in process: the random controller reaches the run's casing PSD in its
direction from the leg accelerometers, and the estimator analyses the controller's measured segment."""

import numpy as np
import pytest

from bench.config import ConfigError, load_config, merge
from bench.lab.executor import run_in_process
from bench.runs.programs import run_plan
from bench.runs.setup import Excitation, campaign_runs, lab_setup
from meter.modal import CASING_AXES

#: A quick random controller: 2 Hz pre-test lines (9 s), 2 s frames, 1 s Welch segments, twelve per
#: estimate (with six, a line's first estimate scatters by 2 dB and the full first step overshoots), one ramp
#: level and one correction at full level; 12 s measured.
QUICK = {"experiments": {"duration_s": 12.0, "single_direction": {"excitation": "controlled"}},
         "controller": {"pretest": {"line_spacing_hz": 2.0}, "quiet_s": 0.5, "settle_s": 0.5, "ramp_db": [-6.0],
                        "random": {"frame_s": 2.0, "segment_s": 1.0, "averages_per_update": 12,
                                   "control_updates": 1}}}


def test_controlled_single_direction_run_reaches_its_casing_psd_in_its_direction_only():
    setup = lab_setup(merge(load_config(), QUICK))
    spec = next(r for r in campaign_runs(setup) if r.name == "single_y")
    assert spec.excitation is Excitation.CONTROLLED_RANDOM and spec.force_rms is None  # no force level
    target = setup.experiments.single_direction.control.y
    assert np.flatnonzero(spec.casing_rms).tolist() == [1]
    run_setup, planned = run_plan(setup, spec)
    assert planned.measured_periods == 23  # 12 s of 1 s segments at 50 % overlap
    result = run_in_process(setup, spec)
    schedule, accuracy = result.control["schedule"], result.control["accuracy"]
    assert planned.analysis_start == schedule["measurement"] > 0
    assert result.n_samples == schedule["end"] == int(round(run_setup.duration_s * setup.fs_hz))
    assert schedule["end"] - schedule["measurement"] == 12 * int(setup.fs_hz)
    assert accuracy["kind"] == "random" and list(accuracy["directions"]) == ["y"] and accuracy["iterations"] == 2
    # What the estimator measured over the segment (its own Welch of the reconstructed casing accelerations)
    cs = result.estimate.spectrum
    df = cs.f_hz[1] - cs.f_hz[0]
    band = (cs.f_hz >= 10.0) & (cs.f_hz <= 500.0)
    rms = {a: np.sqrt(np.sum(cs.psd(a)[band]) * df) for a in CASING_AXES}
    expected = np.sqrt(target.levels[0] * (500.0 - 10.0))  # flat target
    assert abs(20 * np.log10(rms["a_y"] / expected)) < 0.5, (rms, expected)
    # the other translations asked for no motion: more than 30 dB below a_y (open loop, the y force moves
    # alpha_Rx as well: the platform's y-theta_x coupling)
    assert rms["a_x"] < 0.03 * rms["a_y"] and rms["a_z"] < 0.03 * rms["a_y"], rms
    # the controller's own accuracy, from 23 averages of 1 s: a line scatters by 0.93 dB
    y = accuracy["directions"]["y"]
    assert y["rms_error_db"] < 1.5 and abs(y["worst_band_db"]) < 3.0, accuracy


def test_the_default_single_direction_runs_stay_open_loop_and_a_bad_excitation_is_named():
    setup = lab_setup(load_config())
    runs = [r for r in campaign_runs(setup) if r.kind == "single"]
    assert [r.excitation for r in runs] == [Excitation.RANDOM] * 3 and all(r.force_rms is not None for r in runs)
    with pytest.raises(ConfigError, match=r"experiments.single_direction.excitation.*open_loop.*controlled"):
        lab_setup(merge(load_config(), {"experiments": {"single_direction": {"excitation": "closed"}}}))
