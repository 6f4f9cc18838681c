"""The random-target mode on the virtual platform with its DAQ noise: a non-flat target SDM reached on
platforms the controller was not tuned on, specified coherences reached, aborts named and prompt, a
drive independent of the accelerometer block size."""

import json
import re

import numpy as np
import pytest

from tests.vibration_control.harness import (
    ABORT,
    PLATFORMS,
    Plant,
    assert_drive_independent_of_block_size,
    assert_drive_independent_of_the_release,
    assert_on_target,
    run_closed_loop,
    scaled_platform,
    shaker_spec,
)
from vibration_control import (
    Coherence,
    ControlAbort,
    Controller,
    ControllerParams,
    DirectionSpec,
    LineGrid,
    PretestParams,
    RandomController,
    RandomControllerParams,
    random_program,
    table2_program,
)
from vibration_control.bands import Bands

FS = 2400.0
def _band_coherence(ctl, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Ordinary coherence of the measured SDM pooled over each 1/6-octave band of the control band, and
    the number of lines in each band."""
    s = ctl.measured_sdm()
    bands = Bands.on_lines(ctl.grid.f_hz, *ctl.program.spec.control_band_hz)
    cross = bands.sums(s[:, i, j].real) + 1j * bands.sums(s[:, i, j].imag)
    return (np.abs(cross) ** 2 / (bands.sums(s[:, i, i].real) * bands.sums(s[:, j, j].real)),
            bands.sums(np.ones(ctl.grid.bins.size)))


@pytest.mark.parametrize("frequency, mass", PLATFORMS)
def test_random_run_reaches_a_non_flat_target_sdm(frequency, mass):
    prog = random_program(shaker_spec(), measured_s=100.0, seed=3)
    plant = Plant(scaled_platform(frequency, mass, seed=5), FS)
    ctl = RandomController(prog, ControllerParams(), FS, plant.casing_matrix)
    drive = run_closed_loop(ctl, plant, 1000, record_drive=True)
    assert drive.shape == (6, ctl.n_total)
    acc = ctl.accuracy()
    assert_on_target(acc)
    assert acc.iterations == 6  # two ramp levels and four at full level: the default settings
    assert acc.averages == 99 and acc.pretest_s == pytest.approx(36.0)
    # what is left is mostly the estimate's own scatter (0.45 dB for 99 averages), not a control error
    assert np.all(acc.rms_error_db < 1.35 * acc.noise_rms_db), acc.as_dict()
    # uncorrelated target: every pair's measured coherence is the estimate's small bias
    assert np.all(acc.coherence_measured < 0.05), dict(zip(acc.pairs, acc.coherence_measured, strict=True))


def test_specified_coherences_and_phases_are_reached():
    coh = (Coherence("y", "theta_x", 0.6, 45.0), Coherence("x", "z", 0.9, -120.0))
    prog = random_program(shaker_spec(), measured_s=100.0, seed=11, coherences=coh)
    plant = Plant(scaled_platform(0.75, 1.25, seed=12), FS)
    ctl = RandomController(prog, ControllerParams(), FS, plant.casing_matrix)
    run_closed_loop(ctl, plant, 1000)
    acc = ctl.accuracy()
    assert_on_target(acc)
    for c in coh:
        k = acc.pairs.index(f"{c.a}-{c.b}" if c.indices[0] < c.indices[1] else f"{c.b}-{c.a}")
        assert acc.coherence_target[k] == pytest.approx(c.coherence)
        assert abs(acc.coherence_measured[k] - c.coherence) < 0.03, acc.as_dict()["coherence"]
        assert abs(acc.phase_measured_deg[k] - c.phase_deg) < 3.0, acc.as_dict()["coherence"]
        # and in every 1/6-octave band of the control band (a band of one or two lines scatters by about
        # 0.05, one standard deviation at gamma^2 = 0.6, from the 99 averages alone)
        band, _ = _band_coherence(ctl, *c.indices)
        assert np.all(np.abs(band - c.coherence) < 0.1), band
    others = [k for k, p in enumerate(acc.pairs) if p not in ("x-z", "y-theta_x")]
    assert np.all(acc.coherence_measured[others] < 0.05)


def test_a_single_direction_target_leaves_the_other_directions_quiet():
    prog = random_program(shaker_spec(), measured_s=60.0, seed=4, controlled=("y",))
    plant = Plant(scaled_platform(1.25, 0.75, seed=13), FS)
    ctl = RandomController(prog, ControllerParams(), FS, plant.casing_matrix)
    run_closed_loop(ctl, plant, 1000)
    acc = ctl.accuracy()
    assert acc.directions == ("y",) and acc.pairs == ()
    assert_on_target(acc)
    d = json.loads(json.dumps(ctl.accuracy_dict()))  # plain data, for the node's status
    assert d["kind"] == "random" and list(d["directions"]) == ["y"] and d["measured_periods"] == d["averages"] == 59
    # the casing moves in y: the other translations at least 30 dB below it over the control band
    s = ctl.measured_sdm()
    band = (ctl.grid.f_hz >= 5.0) & (ctl.grid.f_hz <= 500.0)
    power = np.einsum("kii->ik", s[band]).real.sum(axis=1)
    assert np.all(power[[0, 2]] < 1e-3 * power[1]), power


def test_an_amplifier_losing_gain_aborts_within_one_control_update():
    prog = random_program(shaker_spec(), measured_s=100.0, seed=21)
    p = scaled_platform(seed=7)
    params = ControllerParams()
    ctl = RandomController(prog, params, FS, Plant(p, FS).casing_matrix)
    s = ctl.schedule
    hop = int(params.random.segment_s * FS) // 2  # of the Welch segments
    window = 2 * hop + (params.random.averages_per_update - 1) * hop  # one estimate (21 s)
    fault = s.measurement + 2 * params.random.averages_per_update * hop + 7 * hop  # inside the third monitor window
    # the amplifiers lose 60 % of their gain (-8 dB). One dead coil of six moves no band by more than 3 dB
    # here: the uncorrelated target spreads every direction over all six coils (a multi-sine's lines, with
    # their fixed phases, can cancel)
    plant = Plant(p, FS, coil_scale=np.full(6, 0.4), fault_sample=fault)
    with pytest.raises(ControlAbort) as info:
        run_closed_loop(ctl, plant, 1000)
    assert ABORT.match(str(info.value)), str(info.value)
    assert "(level +0 dB" in str(info.value)
    # stopped at the end of an estimate, less than an estimate's length after the window that held the fault
    assert fault < ctl.samples_observed <= fault + window + params.random.averages_per_update * hop
    assert (ctl.samples_observed - s.measurement - 2 * hop) % hop == 0
    assert ctl.accuracy().averages == 2 * params.random.averages_per_update  # the windows before the fault
    assert ctl.drive_ready().shape == (6, 0)
    with pytest.raises(ControlAbort, match=ABORT):
        ctl.observe(np.zeros((6, 0)))
    assert ctl.aborted is info.value


def test_an_amplifier_gain_step_crosses_the_abort_band_during_the_ramp():
    prog = random_program(shaker_spec(), measured_s=20.0, seed=4)
    p = scaled_platform(seed=8)
    ctl = RandomController(prog, ControllerParams(), FS, Plant(p, FS).casing_matrix)
    plant = Plant(p, FS, coil_scale=np.full(6, 2.5), fault_sample=ctl.schedule.ramp + 10)  # +8 dB
    with pytest.raises(ControlAbort, match=ABORT) as info:
        run_closed_loop(ctl, plant, 500)
    # the worst band: +8 dB and the first (uncorrected) estimate's scatter
    worst = float(re.search(r"at \+(\d+\.\d) dB", str(info.value)).group(1))
    assert 8.0 < worst < 11.0 and "(level -12 dB" in str(info.value), str(info.value)
    assert ctl.iterations == 0


def test_rms_limit_aborts_at_the_ramp_level_that_exceeds_it():
    base = shaker_spec()
    grid = LineGrid.spanning(FS, 0.5, 1.0, 550.0)
    full_rms = np.sqrt(np.sum(base.psd(grid.f_hz)[2]) * grid.df_hz)
    z = DirectionSpec(frequencies_hz=list(base.z.frequencies_hz), levels=list(base.z.levels),
                      rms_limit=0.4 * full_rms)
    spec = type(base)(x=base.x, y=base.y, z=z, theta_x=base.theta_x, theta_y=base.theta_y, theta_z=base.theta_z)
    plant = Plant(scaled_platform(seed=9), FS)
    params = ControllerParams(pretest=PretestParams(line_amplitude=5e-5))  # the pre-test below the limit
    ctl = RandomController(random_program(spec, 20.0, seed=4), params, FS, plant.casing_matrix)
    with pytest.raises(ControlAbort, match=r"controller: abort: z, RMS [\d.e-]+ beyond the [\d.e-]+ RMS "
                                           r"limit \(at -6 dB\)"):
        run_closed_loop(ctl, plant, 1000)
    assert ctl.iterations == 1  # the -12 dB level (0.25 of full RMS) passed and was corrected


def test_drive_is_independent_of_the_observe_block_size():
    prog = random_program(shaker_spec(), measured_s=30.0, seed=2, coherences=(Coherence("y", "z", 0.5),))
    params = ControllerParams(lead_s=10.0)  # a lead of 24 000 samples, so 24 000-sample blocks can flow
    assert_drive_independent_of_block_size(lambda plant: RandomController(prog, params, FS, plant.casing_matrix), FS, 6)


def test_releasing_determined_drive_early_changes_no_sample_of_it():
    prog = random_program(shaker_spec(), measured_s=30.0, seed=2, coherences=(Coherence("y", "z", 0.5),))
    assert_drive_independent_of_the_release(
        lambda plant: RandomController(prog, ControllerParams(), FS, plant.casing_matrix), FS, 6, (1.25, 0.75))


def test_a_random_run_reuses_the_pretest_of_a_multisine_run():
    p = scaled_platform(1.25, 1.25, seed=12)
    first = Controller(table2_program(shaker_spec(), LineGrid.spanning(FS, 0.5, 1.0, 550.0), 1, 30),
                       ControllerParams(), FS, Plant(p, FS).casing_matrix)
    run_closed_loop(first, Plant(p, FS), 1000)
    plant = Plant(scaled_platform(1.25, 1.25, seed=14), FS)
    ctl = RandomController(random_program(shaker_spec(-6.0), 100.0, seed=5), ControllerParams(), FS,
                           plant.casing_matrix, pretest=first.pretest_result)
    assert ctl.schedule.ramp == 0 and ctl.samples_observed == 0
    run_closed_loop(ctl, plant, 1000)
    acc = ctl.accuracy()
    assert_on_target(acc)
    assert acc.pretest_reused and acc.pretest_s == first.accuracy().pretest_s


def test_the_node_interface_refuses_samples_never_driven():
    prog = random_program(shaker_spec(), measured_s=10.0, seed=2)
    ctl = RandomController(prog, ControllerParams(), FS, np.eye(6))
    d = ctl.drive_ready()
    assert d.shape == (6, int(0.25 * FS))
    assert ctl.drive_ready().shape == (6, 0)
    with pytest.raises(ValueError, match="released"):
        ctl.observe(np.zeros((6, d.shape[1] + 1)))
    assert ctl.accuracy() is None and ctl.accuracy_dict() is None
    with pytest.raises(ValueError, match="even whole number"):
        RandomController(prog, ControllerParams(random=RandomControllerParams(frame_s=1.0005)), FS, np.eye(6))
    for bad in ({"frame_s": 0.0}, {"averages_per_update": 1}, {"memory_updates": 0}):
        with pytest.raises(ValueError):
            RandomControllerParams(**bad)
    with pytest.raises(ValueError, match="ramp_db"):  # the ramp is the controller's, shared by both modes
        ControllerParams(ramp_db=[0.0])
