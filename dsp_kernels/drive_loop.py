"""Compiled end-of-period steps of the meter's drive (:class:`meter.drive.Drive`).

At the end of each control period (:func:`period_end`): the phase detector's least-squares fit of
y_act ~ b sin theta + a cos theta from its five running sums, the reference phase advanced by the period,
then (once the start-up is over) the PLL and the amplitude loop (PI controllers, anti-windup at the
actuator limit) and the lock test. During the start-up (:func:`startup_period`): the next step of the
sweep or the ring-down, until the record is complete (its fit is Python's: :func:`meter.drive.resonance_from_record`).
:class:`~meter.drive.Drive` calls them after each period, and the instrument's block kernel
(:func:`dsp_kernels.instrument.meter_block`) calls the same functions in its loop, so both run one
implementation.

The loop state and constants are float64 arrays indexed by the names below (the state in place).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsp_kernels.compiled import call_value

#: Loop state (in/out): reference phase at the period start [rad], frequency used in the period and
#: PLL integrator [rad/s], amplitude-loop integrator and moment amplitude G [N m].
PHASE0, OMEGA, OMEGA_INT, G_INT, GAIN = range(5)
LOOP_SIZE = 5

#: Loop constants: PI gains of the PLL [rad/s per rad, rad/s^2 per rad] and of the amplitude loop
#: [N m per m, N m/s per m], the actuator limit [N m], the period [s], the amplitude set-point [m], the
#: PLL's minimum amplitude [m], the lock tolerances [rad, -].
KP_PLL, KI_PLL, KP_AMP, KI_AMP, G_MAX, T_PERIOD, AMPLITUDE_M, PLL_MIN_AMPLITUDE_M, LOCK_PHASE_RAD, \
    LOCK_AMPLITUDE = range(10)
GAINS_SIZE = 10


@numba.njit(inline="always")
def _fmod(x, y):  # pragma: no cover
    """C's fmod (numba has no math.fmod): the exact remainder with the sign of x (% of non-negatives)."""
    r = abs(x) % y
    return r if x >= 0 else -r


@numba.njit(cache=True, nogil=True)
def _period_end(acc, loop, gains, loops_on):  # pragma: no cover
    ys, yc, ss, sc, cc = acc[0], acc[1], acc[2], acc[3], acc[4]
    for i in range(5):
        acc[i] = 0.0
    det = ss * cc - sc * sc
    b = (cc * ys - sc * yc) / det  # least-squares fit y ~ b sin(theta) + a cos(theta)
    a = (ss * yc - sc * ys) / det
    amplitude = math.hypot(a, b)
    error = math.atan2(a, b)
    # Advance the reference phase with the frequency used in the period just ended.
    loop[PHASE0] = _fmod(loop[PHASE0] + loop[OMEGA] * gains[T_PERIOD], 2 * math.pi)
    if not loops_on:
        return amplitude, error, False
    t_period = gains[T_PERIOD]
    if amplitude >= gains[PLL_MIN_AMPLITUDE_M]:
        loop[OMEGA_INT] += gains[KI_PLL] * t_period * error
        loop[OMEGA] = loop[OMEGA_INT] + gains[KP_PLL] * error
    amp_error = gains[AMPLITUDE_M] - amplitude
    g_max = gains[G_MAX]
    demand = loop[G_INT] + gains[KP_AMP] * amp_error
    # Anti-windup: the integrator holds while the actuator limit stops the moment following it.
    if not ((demand >= g_max and amp_error > 0) or (demand <= 0.0 and amp_error < 0)):
        loop[G_INT] = min(max(loop[G_INT] + gains[KI_AMP] * t_period * amp_error, 0.0), g_max)
    loop[GAIN] = min(max(loop[G_INT] + gains[KP_AMP] * amp_error, 0.0), g_max)
    locked = abs(error) < gains[LOCK_PHASE_RAD] and abs(amplitude / gains[AMPLITUDE_M] - 1) < gains[LOCK_AMPLITUDE]
    return amplitude, error, locked


@numba.njit(cache=True, nogil=True)
def _startup_period(loop, sample, period, sweep_f, sweep_moment, startup_samples):  # pragma: no cover
    k = sample // period  # periods done
    if k < sweep_f.size:
        loop[OMEGA] = 2 * np.pi * sweep_f[k]
        loop[GAIN] = sweep_moment
        return False
    if sample < startup_samples:
        loop[GAIN] = 0.0  # ring-down
        return False
    return True


def startup_period(loop, sample: int, period: int, sweep_f, sweep_moment: float, startup_samples: int) -> bool:
    """The start-up's step at the end of the period ending at the absolute ``sample``, in place: the sweep's
    next frequency ``sweep_f[k]`` [Hz] at the moment ``sweep_moment`` [N m] while k = sample // period is
    within the sweep, then no moment (ring-down) until ``startup_samples``. Returns True once the record
    is complete (then ``loop`` is left as it is: the caller fits the record and designs the loops)."""
    return bool(call_value(_startup_period, "drive_startup_period", loop, int(sample), int(period), sweep_f,
                           float(sweep_moment), int(startup_samples)))


def period_end(acc, loop, gains, loops_on: bool) -> tuple[float, float, bool]:
    """End one control period, in place.

    Parameters
    ----------
    acc : (5,) float64
        The period's sums of y_act sin, y_act cos, sin^2, sin cos, cos^2 (zeroed here).
    loop : (LOOP_SIZE,) float64
        Loop state (:data:`PHASE0` .. :data:`GAIN`), advanced in place.
    gains : (GAINS_SIZE,) float64
        Loop constants (:data:`KP_PLL` .. :data:`LOCK_AMPLITUDE`).
    loops_on : bool
        False during the start-up: only the fit and the phase advance.

    Returns
    -------
    amplitude, error, locked : float, float, bool
        |y_act| = hypot(a, b) [m], the phase error atan2(a, b) [rad] (zero at resonance), and whether both
        are within the lock tolerances (False while ``loops_on`` is False).
    """
    amplitude, error, locked = call_value(_period_end, "drive_period_end", acc, loop, gains, bool(loops_on))
    return float(amplitude), float(error), bool(locked)
