"""The drive loop: resonance search on the model, and the PLL/amplitude loops closed around the tube."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import optimize, signal

from bench.config import ConfigError, build
from meter.drive import Drive, DriveParams, actuation_resonance
from meter.paper_data import TABLE1_EXPERIMENT_HZ, TABLE1_MODEL_HZ
from meter.simulation import ModalSimulator

FS_HZ = 24000.0


@pytest.fixture(scope="module")
def drive_params(cfg):
    return build(DriveParams, cfg["meter"]["drive"], "meter.drive")


def test_actuation_resonance_of_the_paper_model(nominal):
    plant = actuation_resonance(nominal)
    f3, zeta = TABLE1_MODEL_HZ[2], nominal.damping_ratios[2]
    w3 = 2 * np.pi * f3
    # Mode 3 alone: H = y_act3 b_act3 / (w3^2 - w^2 + 2 i zeta w3 w), 90 degrees at w3. Mode 7's
    # quasi-static background (~1e-2 of the resonant gain) shifts the crossing by ~zeta * 1e-2 * f3.
    assert plant.frequency_hz == pytest.approx(f3, abs=1e-3)
    single_mode_gain = nominal.y_act_row[2] * nominal.b_act[2] / (2 * zeta * w3**2)
    assert plant.gain_m_per_n_m == pytest.approx(single_mode_gain, rel=1e-2)
    assert plant.decay_rate_s == pytest.approx(zeta * w3, rel=1e-6)
    assert plant.polarity == 1


def test_sampled_resonance_includes_the_hold_delay(as_built):
    """The ZOH moment lags by half a sample, pi f / fs; the 90-degree point moves by -sigma tan(pi f / fs)."""
    continuous = actuation_resonance(as_built)
    sampled = actuation_resonance(as_built, fs_hz=FS_HZ)
    delay = np.pi * continuous.frequency_hz / FS_HZ
    expected_shift = -continuous.decay_rate_s * np.tan(delay) / (2 * np.pi)
    assert sampled.frequency_hz - continuous.frequency_hz == pytest.approx(expected_shift, rel=0.05)
    assert sampled.gain_m_per_n_m == pytest.approx(continuous.gain_m_per_n_m, rel=1e-3)


def _discrete_resonance(model, polarity):
    """Drive frequency where the sampled y_act lags the sampled moment by exactly 90 degrees."""
    A, B, C, D = model.state_space(0.0, outputs="act_cor")
    Ad, Bd, Cd, _, _ = signal.cont2discrete((A, B, C, D), 1 / FS_HZ, "zoh")

    def re_h(f):
        z = np.exp(2j * np.pi * f / FS_HZ)
        return (polarity * Cd[0] @ np.linalg.solve(z * np.eye(Ad.shape[0]) - Ad, Bd[:, 0])).real

    return optimize.brentq(re_h, 87.5, 89.0, xtol=1e-10)


def _closed_loop(model, params, seconds, initial_frequency_hz=None):
    """The drive closed around a ModalSimulator fed sample by sample with its moment (no instrument)."""
    plant = actuation_resonance(model, fs_hz=FS_HZ)
    drive = Drive(params, FS_HZ, plant, initial_frequency_hz)
    sim = ModalSimulator(model, FS_HZ, outputs="act_cor")
    u = np.zeros((7, params.control_period_samples))
    history = []
    for _ in range(int(seconds * FS_HZ) // params.control_period_samples):
        seg = drive.next_segment(params.control_period_samples)
        u[0] = seg.moment
        y_act = sim.process(u)[0]
        drive.observe(seg, y_act)
        history.append(drive.status)
    return drive, history


def test_pull_in_from_rest_at_the_nominal_frequency(as_built, drive_params):
    """From rest, starting at the model's 87.0 Hz, the loops lock on the as-built tube (88.3 Hz)."""
    params = replace(drive_params, startup="rest")
    drive, history = _closed_loop(as_built, params, seconds=5.0, initial_frequency_hz=TABLE1_MODEL_HZ[2])
    final = history[-1]
    f_res = _discrete_resonance(as_built, drive.plant.polarity)
    # Table 1's 88.3 Hz, up to the ZOH half-sample delay (phase pi f/fs shifts the 90-degree point by
    # sigma/(2 pi) * pi f/fs ~ 2 mHz) and mode 7's background (< 1 mHz).
    assert final.frequency_hz == pytest.approx(TABLE1_EXPERIMENT_HZ[2], abs=5e-3)
    assert final.frequency_hz == pytest.approx(f_res, abs=1e-5)
    assert final.amplitude_m == pytest.approx(params.amplitude_m, rel=1e-3)
    assert final.locked
    # It was not locked at the start, and it locked within a few seconds.
    locked_at = next(k for k, s in enumerate(history) if all(h.locked for h in history[k:]))
    t_lock = locked_at * params.control_period_samples / FS_HZ
    assert 0.1 < t_lock < 3.0


def test_steady_state_start_holds(as_built, drive_params):
    """Started at the model's sampled resonance with the model's moment, the loops do not move."""
    plant = actuation_resonance(as_built, fs_hz=FS_HZ)
    drive = Drive(replace(drive_params, startup="steady_state"), FS_HZ, plant)
    sim = ModalSimulator(as_built, FS_HZ, outputs="act_cor")
    sim.set_sinusoid_steady_state(drive.moment_amplitude, drive.period_phase, drive.step_rad)
    n = drive_params.control_period_samples
    for _ in range(100):
        seg = drive.next_segment(n)
        drive.observe(seg, sim.process_sinusoid(seg.amplitude, seg.phase0, seg.step, 0, n)[0])
    status = drive.status
    # The brentq search stops at 1e-9 Hz; a detuning df leaves a phase error of ~2 pi df / sigma.
    assert status.frequency_hz == pytest.approx(plant.frequency_hz, abs=1e-7)
    assert abs(status.phase_error_rad) < 1e-6
    assert status.amplitude_m == pytest.approx(drive_params.amplitude_m, rel=1e-6)
    assert status.moment_n_m == pytest.approx(drive.steady_state_moment_n_m, rel=1e-6)
    assert status.locked


def test_segments_split_at_control_period_boundaries(as_built, drive_params):
    drive = Drive(drive_params, FS_HZ, actuation_resonance(as_built))
    n = drive_params.control_period_samples
    seg = drive.next_segment(100)
    assert (seg.offset, seg.length) == (0, 100)
    drive.observe(seg, np.zeros(100))
    seg = drive.next_segment(10 * n)
    assert (seg.offset, seg.length) == (100, n - 100)
    # Reference phase continues across the split: theta = phase0 + step * j.
    assert seg.phase[0] == pytest.approx(seg.phase0 + seg.step * 100)
    with pytest.raises(ValueError, match="shape"):
        drive.observe(seg, np.zeros(3))


def test_params_are_validated(cfg, drive_params, as_built):
    table = dict(cfg["meter"]["drive"])
    with pytest.raises(ConfigError, match="amplitude_m"):
        build(DriveParams, {**table, "amplitude_m": -1.0}, "meter.drive")
    with pytest.raises(ConfigError, match="control_period_samples"):
        build(DriveParams, {**table, "control_period_samples": 0}, "meter.drive")
    with pytest.raises(ConfigError, match="startup"):
        build(DriveParams, {**table, "startup": "guess"}, "meter.drive")
    with pytest.raises(ConfigError, match="search_half_width"):
        build(DriveParams, {**table, "search_half_width": 0.0}, "meter.drive")
    fast = replace(drive_params, pll_bandwidth_hz=50.0)
    with pytest.raises(ValueError, match="update rate"):
        Drive(fast, FS_HZ, actuation_resonance(as_built))
