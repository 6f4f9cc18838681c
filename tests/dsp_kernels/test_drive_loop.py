"""The drive's compiled period step against its closed forms, branch by branch."""

import math

import numpy as np
import pytest

from dsp_kernels import drive_loop as dl

PERIOD_S = 0.05
GAINS = {dl.KP_PLL: 12.1, dl.KI_PLL: 39.5, dl.KP_AMP: 3.0e3, dl.KI_AMP: 4.0e4, dl.G_MAX: 2.0e-3, dl.T_PERIOD: PERIOD_S,
         dl.AMPLITUDE_M: 5e-6, dl.PLL_MIN_AMPLITUDE_M: 2.5e-7, dl.LOCK_PHASE_RAD: 0.02, dl.LOCK_AMPLITUDE: 0.01}


def _gains(**changes) -> np.ndarray:
    g = np.zeros(dl.GAINS_SIZE)
    for k, v in GAINS.items():
        g[k] = v
    for k, v in changes.items():
        g[getattr(dl, k)] = v
    return g


def _sums(b: float, a: float, omega: float, n: int = 1200, fs: float = 24000.0) -> np.ndarray:
    """The phase detector's sums over one period of y = b sin theta + a cos theta."""
    theta = 0.3 + omega / fs * np.arange(n)
    sn, cs = np.sin(theta), np.cos(theta)
    y = b * sn + a * cs
    return np.array([sn @ y, cs @ y, sn @ sn, sn @ cs, cs @ cs])


def _loop(phase0=1.0, omega=2 * np.pi * 88.0, omega_int=2 * np.pi * 88.1, g_int=1.0e-3, gain=1.1e-3) -> np.ndarray:
    loop = np.zeros(dl.LOOP_SIZE)
    loop[[dl.PHASE0, dl.OMEGA, dl.OMEGA_INT, dl.G_INT, dl.GAIN]] = phase0, omega, omega_int, g_int, gain
    return loop


def test_the_fit_recovers_amplitude_and_phase_and_the_phase_advances():
    b, a = 4.8e-6, 1.2e-7
    acc = _sums(b, a, 2 * np.pi * 88.0)
    loop = _loop()
    amplitude, error, locked = dl.period_end(acc, loop, _gains(), False)
    # The least-squares fit of a noise-free sinusoid: exact up to rounding of the sums.
    assert amplitude == pytest.approx(math.hypot(a, b), rel=1e-10)
    assert error == pytest.approx(math.atan2(a, b), rel=1e-8)
    assert not locked
    assert np.all(acc == 0.0)
    assert loop[dl.PHASE0] == math.fmod(1.0 + 2 * np.pi * 88.0 * PERIOD_S, 2 * math.pi)
    # Without the loops only the phase moves.
    np.testing.assert_array_equal(loop[1:], _loop()[1:])


def test_the_loops_step_as_their_pi_laws():
    acc = _sums(4.9e-6, 5e-8, 2 * np.pi * 88.0)
    loop, g = _loop(), _gains()
    amplitude, error, locked = dl.period_end(acc, loop, g, True)
    t = PERIOD_S
    omega_int = 2 * np.pi * 88.1 + GAINS[dl.KI_PLL] * t * error
    assert loop[dl.OMEGA_INT] == omega_int
    assert loop[dl.OMEGA] == omega_int + GAINS[dl.KP_PLL] * error
    amp_error = 5e-6 - amplitude
    g_int = 1.0e-3 + GAINS[dl.KI_AMP] * t * amp_error
    assert loop[dl.G_INT] == g_int
    assert loop[dl.GAIN] == g_int + GAINS[dl.KP_AMP] * amp_error
    # 0.01 rad and 2 % off the set-point: the phase is within its tolerance, the amplitude is not.
    assert abs(error) < 0.02 and not locked


def test_lock_when_both_are_within_tolerance():
    _, _, locked = dl.period_end(_sums(5.01e-6, 2e-8, 2 * np.pi * 88.0), _loop(), _gains(), True)
    assert locked


def test_the_pll_holds_below_its_minimum_amplitude():
    loop = _loop()
    amplitude, _, _ = dl.period_end(_sums(1e-7, 5e-8, 2 * np.pi * 88.0), loop, _gains(), True)
    assert amplitude < GAINS[dl.PLL_MIN_AMPLITUDE_M]
    assert loop[dl.OMEGA] == 2 * np.pi * 88.0 and loop[dl.OMEGA_INT] == 2 * np.pi * 88.1


@pytest.mark.parametrize("g_int, amplitude, holds", [
    (2.0e-3, 1e-6, True),    # at the actuator limit and still too small: the integrator holds
    (0.0, 9e-6, True),       # at zero moment and too large: holds
    (1.0e-3, 4.9e-6, False),  # the demand inside the range: integrates
])
def test_anti_windup(g_int, amplitude, holds):
    loop = _loop(g_int=g_int)
    dl.period_end(_sums(amplitude, 0.0, 2 * np.pi * 88.0), loop, _gains(), True)
    assert (loop[dl.G_INT] == g_int) == holds
    assert 0.0 <= loop[dl.GAIN] <= GAINS[dl.G_MAX]


@pytest.mark.parametrize("x", [7.5, -7.5, 0.0, 2 * math.pi, -1e-300, 1e6 + 0.1])
def test_fmod_is_c_fmod(x):
    assert dl._fmod(x, 2 * math.pi) == math.fmod(x, 2 * math.pi)


def test_the_start_up_sweeps_rings_down_then_hands_over_the_record():
    sweep_f = np.array([80.0, 81.0, 82.0])
    loop = _loop(gain=0.0)
    period, startup = 1200, 5 * 1200  # three sweep periods, two of ring-down
    steps = []
    for k in range(1, 6):
        done = dl.startup_period(loop, k * period, period, sweep_f, 2e-4, startup)
        steps.append((done, loop[dl.OMEGA], loop[dl.GAIN]))
    # after period k the next one drives sweep_f[k] (the first one, sweep_f[0], is set up by the drive)
    assert steps[0] == (False, 2 * np.pi * 81.0, 2e-4)
    assert steps[1] == (False, 2 * np.pi * 82.0, 2e-4)
    assert steps[2][0] is False and steps[2][2] == 0.0  # ring-down: no moment
    assert steps[3][0] is False and steps[3][2] == 0.0
    assert steps[4][0] is True  # the record is complete: the caller fits it
