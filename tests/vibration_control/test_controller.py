"""The closed loop on the virtual platform with its DAQ noise: targets reached on platforms the
controller was not tuned on, aborts named and prompt, a drive independent of the block size."""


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
from vibration_control.controller import abort_sides
from vibration_control import (
    ControlAbort,
    Controller,
    ControllerParams,
    DirectionSpec,
    LineGrid,
    PretestParams,
    broadband_program,
    table2_program,
)

FS = 2400.0  # the platform simulation is exact (ZOH) at any rate; 1-550 Hz needs only > 1.1 kHz
GRID = LineGrid.spanning(FS, 0.5, 1.0, 550.0)  # 2 s period: the fast tests' reduced Table 2 grid
@pytest.mark.parametrize("frequency, mass", PLATFORMS)
def test_table2_like_run_reaches_its_target(frequency, mass):
    prog = table2_program(shaker_spec(), GRID, measured_periods=3, seed=21)
    plant = Plant(scaled_platform(frequency, mass, seed=5), FS)
    ctl = Controller(prog, ControllerParams(), FS, plant.casing_matrix)
    drive = run_closed_loop(ctl, plant, 1000, record_drive=True)
    assert drive.shape == (6, ctl.n_total)
    acc = ctl.accuracy()
    assert_on_target(acc)
    assert acc.measured_periods == 3
    assert acc.iterations == 4  # two ramp levels and two at full level: the default settings
    assert acc.pretest_s == pytest.approx(36.0)
    # the measurement segment is whole periods of a frozen drive
    s = ctl.schedule
    assert s.end == ctl.n_total and s.end - s.measurement == 3 * GRID.period_samples
    n = GRID.period_samples
    seg = drive[:, s.measurement:s.end].reshape(6, 3, n)
    np.testing.assert_array_equal(seg[:, 0], seg[:, 2])


@pytest.mark.parametrize("frequency, mass", PLATFORMS[:3])
def test_broadband_like_orthogonal_run_reaches_its_target(frequency, mass):
    prog = broadband_program(shaker_spec(-3.0), LineGrid.spanning(FS, 0.5, 25.0, 640.0), n_realisations=6,
                             transient_periods=3, measured_periods=2, seed=8)
    plant = Plant(scaled_platform(frequency, mass, seed=6), FS)
    ctl = Controller(prog, ControllerParams(), FS, plant.casing_matrix)
    drive = run_closed_loop(ctl, plant, 2400, record_drive=True)
    assert_on_target(ctl.accuracy())
    assert ctl.accuracy().measured_periods == 12
    s = ctl.schedule
    n, per = GRID.period_samples, 3 + 2
    assert s.end - s.measurement == 6 * per * n
    # frozen drive in each realisation's measured periods; the realisations differ
    real = drive[:, s.measurement:s.end].reshape(6, 6, per, n)
    np.testing.assert_array_equal(real[:, :, 3], real[:, :, 4])
    assert not np.allclose(real[:, 0, 4], real[:, 1, 4])


def test_a_coil_losing_half_its_gain_aborts_within_one_control_update():
    prog = table2_program(shaker_spec(), GRID, measured_periods=4, seed=21)
    p = scaled_platform(seed=7)
    params = ControllerParams()
    ctl = Controller(prog, params, FS, Plant(p, FS).casing_matrix)
    fault = ctl.schedule.measurement + GRID.period_samples + GRID.period_samples // 3  # 2nd period
    half = np.ones(6)
    half[2] = 0.5
    plant = Plant(p, FS, coil_scale=half, fault_sample=fault)
    with pytest.raises(ControlAbort) as info:
        run_closed_loop(ctl, plant, 1000)
    assert ABORT.match(str(info.value)), str(info.value)
    # the measured period in which the fault happens is the one that stops the run
    first_end = ctl.schedule.measurement + 2 * GRID.period_samples
    assert ctl.samples_observed == first_end, (ctl.samples_observed, first_end)
    assert ctl.accuracy().measured_periods == 1  # only the period before the fault was counted
    # stopped: no more drive, and the abort is repeated to whoever goes on feeding samples
    assert ctl.drive_ready().shape == (6, 0)
    with pytest.raises(ControlAbort, match=ABORT):
        ctl.observe(np.zeros((6, 0)))
    assert ctl.aborted is info.value


def test_an_amplifier_gain_step_crosses_the_abort_band_during_the_ramp():
    prog = table2_program(shaker_spec(), GRID, measured_periods=2, seed=4)
    p = scaled_platform(seed=8)
    ctl = Controller(prog, ControllerParams(), FS, Plant(p, FS).casing_matrix)
    fault = ctl.schedule.ramp + 10  # every coil at 2.5x its current from the ramp's start (+8 dB)
    plant = Plant(p, FS, coil_scale=np.full(6, 2.5), fault_sample=fault)
    with pytest.raises(ControlAbort, match=ABORT) as info:
        run_closed_loop(ctl, plant, 500)
    assert "at +8." in str(info.value) and "(level -12 dB" in str(info.value)
    assert ctl.iterations == 0


def test_rms_limit_aborts_at_the_ramp_level_that_exceeds_it():
    base = shaker_spec()
    z = base.z
    full_rms = np.sqrt(np.sum(base.line_amplitudes(GRID.f_hz, GRID.df_hz)[2] ** 2 / 2))
    limited = DirectionSpec(frequencies_hz=list(z.frequencies_hz), levels=list(z.levels),
                            rms_limit=0.4 * full_rms)
    spec = type(base)(x=base.x, y=base.y, z=limited, theta_x=base.theta_x, theta_y=base.theta_y,
                      theta_z=base.theta_z)
    prog = table2_program(spec, GRID, measured_periods=2, seed=4)
    plant = Plant(scaled_platform(seed=9), FS)
    # a lab sets its pre-test below the test's limits (the default level moves z 0.03 m/s^2 RMS)
    params = ControllerParams(pretest=PretestParams(line_amplitude=5e-5))
    ctl = Controller(prog, params, FS, plant.casing_matrix)
    with pytest.raises(ControlAbort, match=r"controller: abort: z, RMS [\d.e-]+ beyond the [\d.e-]+ RMS "
                                           r"limit \(at -6 dB\)"):
        run_closed_loop(ctl, plant, 1000)
    assert ctl.iterations == 1  # the -12 dB level (0.25 of full) passed and was corrected


def test_drive_is_independent_of_the_observe_block_size():
    prog = table2_program(shaker_spec(), GRID, measured_periods=2, seed=2)
    params = ControllerParams(lead_s=10.0)  # a lead of 24 000 samples, so 24 000-sample blocks can flow
    assert_drive_independent_of_block_size(lambda plant: Controller(prog, params, FS, plant.casing_matrix), FS, 4)


def test_releasing_determined_drive_early_changes_no_sample_of_it():
    prog = broadband_program(shaker_spec(), GRID, n_realisations=6, transient_periods=3, measured_periods=2,
                             seed=5)
    # on a platform off the nominal one (suspension 0.75x, mass 1.25x)
    assert_drive_independent_of_the_release(lambda plant: Controller(prog, ControllerParams(), FS,
                                                                     plant.casing_matrix), FS, 10, (0.75, 1.25))


def test_broadband_drive_is_independent_of_the_block_size_across_updates_and_realisations():
    prog = broadband_program(shaker_spec(), GRID, n_realisations=6, transient_periods=3, measured_periods=2,
                             seed=5)
    drives = []
    for block in (97, 240, 600):  # up to the default lead of 0.25 s
        plant = Plant(scaled_platform(seed=3), FS)
        ctl = Controller(prog, ControllerParams(), FS, plant.casing_matrix)
        drives.append(run_closed_loop(ctl, plant, block, record_drive=True))
        assert ctl.iterations == 10  # ramp 2, full level 2, one per realisation's transient periods
    for d in drives[1:]:
        np.testing.assert_array_equal(d, drives[0])


def test_observing_samples_never_driven_is_refused():
    prog = table2_program(shaker_spec(), GRID, measured_periods=1, seed=2)
    ctl = Controller(prog, ControllerParams(), FS, np.eye(6))
    d = ctl.drive_ready()
    assert d.shape == (6, int(0.25 * FS))
    assert ctl.drive_ready().shape == (6, 0)
    with pytest.raises(ValueError, match="released"):
        ctl.observe(np.zeros((6, d.shape[1] + 1)))
    with pytest.raises(ValueError, match="fs_hz"):
        Controller(prog, ControllerParams(), 2000.0, np.eye(6))


def _random_h(rng, n):
    return rng.standard_normal((n, 6, 6)) + 1j * rng.standard_normal((n, 6, 6))


def test_first_update_is_the_secant_step_and_later_ones_average_along_a_direction():
    rng = np.random.default_rng(0)
    prog = table2_program(shaker_spec(), GRID, measured_periods=1, seed=2)
    ctl = Controller(prog, ControllerParams(forgetting=1.0), FS, np.eye(6))
    n = GRID.bins.size
    ctl._H = _random_h(rng, n)
    ctl._P = 1e9 * np.broadcast_to(np.eye(6), (n, 6, 6))  # a prior worth 1e-9 of one measured period
    h_true = ctl._H + 0.1 * _random_h(rng, n)
    d = rng.standard_normal((n, 6)) + 1j * rng.standard_normal((n, 6))
    y = np.einsum("koi,ki->ko", h_true, d)
    h_old = ctl._H.copy()
    ctl._secant_update(d, y)
    # the secant (Broyden) step: H reproduces the measured pair ...
    np.testing.assert_allclose(np.einsum("koi,ki->ko", ctl._H, d), y, rtol=1e-7, atol=1e-9)
    # ... by a rank-one change: directions orthogonal to d are left as they were
    v = rng.standard_normal((n, 6)) + 1j * rng.standard_normal((n, 6))
    v -= d * (np.sum(np.conj(d) * v, axis=1) / np.sum(np.abs(d) ** 2, axis=1))[:, None]
    np.testing.assert_allclose(np.einsum("koi,ki->ko", ctl._H, v), np.einsum("koi,ki->ko", h_old, v),
                               rtol=1e-7, atol=1e-7)
    # a second, noisy measurement along d (twice the drive: four times the weight) is averaged with it
    noise = 0.01 * (rng.standard_normal((n, 6)) + 1j * rng.standard_normal((n, 6)))
    ctl._secant_update(2 * d, 2 * y + noise)
    expected = y + (4 / 5) * noise / 2  # weights 1 and 4 of the two estimates of H d: y and y + noise / 2
    np.testing.assert_allclose(np.einsum("koi,ki->ko", ctl._H, d), expected, rtol=1e-6, atol=1e-8)
    assert ctl.iterations == 2


def test_the_default_pretest_exceeds_a_tight_rms_limit_and_stops_there():
    base = shaker_spec()
    limited = DirectionSpec(frequencies_hz=list(base.z.frequencies_hz), levels=list(base.z.levels), rms_limit=0.01)
    spec = type(base)(x=base.x, y=base.y, z=limited, theta_x=base.theta_x, theta_y=base.theta_y,
                      theta_z=base.theta_z)
    plant = Plant(scaled_platform(), FS)
    ctl = Controller(table2_program(spec, GRID, 1, 4), ControllerParams(), FS, plant.casing_matrix)
    with pytest.raises(ControlAbort, match=r"controller: abort: z, RMS [\d.]+ beyond the 0.01 RMS limit \(the pre-test\)"):
        run_closed_loop(ctl, plant, 1000)
    assert ctl.samples_observed == int(FS / PretestParams().line_spacing_hz)  # its first period


def test_a_later_run_reuses_the_pretest_of_an_earlier_one():
    p = scaled_platform(1.25, 1.25, seed=12)
    first = Controller(table2_program(shaker_spec(), GRID, 1, 30), ControllerParams(), FS, Plant(p, FS).casing_matrix)
    run_closed_loop(first, Plant(p, FS), 1000)
    # the next level of the test, on the same set-up (a new noise realisation: another DAQ seed)
    prog = table2_program(shaker_spec(-10.0), GRID, 2, 31)
    plant = Plant(scaled_platform(1.25, 1.25, seed=13), FS)
    ctl = Controller(prog, ControllerParams(), FS, plant.casing_matrix, pretest=first.pretest_result)
    assert ctl.schedule.ramp == 0
    assert ctl.n_total == first.n_total - first.schedule.ramp + GRID.period_samples  # no pre-test, one period more
    run_closed_loop(ctl, plant, 1000)
    acc = ctl.accuracy()
    assert_on_target(acc)
    assert acc.pretest_reused and acc.pretest_s == first.accuracy().pretest_s


def test_near_the_noise_floor_the_error_is_the_measurement_noise_the_pretest_predicts():
    prog = table2_program(shaker_spec(-42.0), GRID, measured_periods=4, seed=40)  # about 17 dB line SNR
    plant = Plant(scaled_platform(0.75, 1.25, seed=41), FS)
    ctl = Controller(prog, ControllerParams(), FS, plant.casing_matrix)
    run_closed_loop(ctl, plant, 1000)
    acc = ctl.accuracy()
    assert_on_target(acc)
    assert np.all(acc.snr_db > 10) and np.all(acc.snr_db < 25), acc.snr_db
    # the small-noise prediction slightly overstates low-SNR lines (the logarithm compresses): the measured
    # error is of its size and not above it, so the controller adds nothing the noise does not explain
    ratio = acc.rms_error_db / acc.noise_rms_db
    assert np.all((ratio > 0.5) & (ratio < 1.2)), (ratio, acc.as_dict())


def test_abort_sides_follow_the_band_powers_noise_scatter():
    """The scatter formula against Monte Carlo of sum |S + N|^2, and the closed-form thresholds at 5 sigma:
    the lower side of -6 dB needs 2 s + 1 <= (0.75 s / 5)^2 for one line at line SNR s (s >= 89.4, 19.5 dB),
    the upper side of +6 dB s >= 6.07 (7.9 dB)."""
    rng = np.random.default_rng(3)
    for lines, snr in ((1, 10.0), (4, 30.0)):
        s2 = np.full(lines, snr)  # |S|^2 with E|N|^2 = 1
        noise = (rng.standard_normal((200_000, lines)) + 1j * rng.standard_normal((200_000, lines))) / np.sqrt(2)
        p = np.sum(np.abs(np.sqrt(s2) + noise) ** 2, axis=1)
        predicted = np.sqrt(np.sum(2 * s2 + 1.0))
        assert abs(p.std() / predicted - 1) < 0.02  # 200 000 draws: the std's own scatter is ~0.3 %
        assert abs(p.mean() - np.sum(s2 + 1.0)) < 5 * predicted / np.sqrt(200_000)
    def one_line(s):
        return tuple(bool(side[0]) for side in abort_sides(np.array([s]), np.array([2 * s]), np.array([1.0]), 6.0, 5.0))

    assert one_line(89.0) == (False, True) and one_line(90.0) == (True, True)
    assert one_line(6.0) == (False, False) and one_line(6.2) == (False, True)
    ten = abort_sides(np.array([10 * 9.4]), np.array([10 * 2 * 9.4]), np.array([10.0]), 6.0, 5.0)
    assert [bool(side[0]) for side in ten] == [True, True]  # 9.7 dB per line over ten lines
    none = abort_sides(np.array([0.0]), np.array([0.0]), np.array([1.0]), 6.0, 5.0)
    assert [bool(side[0]) for side in none] == [False, False]
