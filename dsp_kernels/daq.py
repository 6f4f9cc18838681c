"""Compiled kernels of an accelerometer channel and its DAQ: noise, sensitivity, rounding, clipping.

:func:`quantise` takes the noise draws as an array; :func:`draw_quantise` draws them itself from the
channel's ``numpy.random.Generator``, the same stream as ``standard_normal((n, n_ch))`` (numba runs
numpy's own algorithm on the generator's bit generator, whose state it advances), about 3x faster than
numpy's array fill and without the (n, n_ch) temporary. Both run the same per-reading code.

The kernels run without the GIL and do not take the generator's lock: a generator passed here must not
be drawn from by another thread meanwhile (each sensor array owns its own).
"""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call_value


@numba.njit(cache=True, nogil=True)
def _reading(a, noise, noise_rms, sensitivity, quantum, top):  # pragma: no cover
    """One reading: the operations of (round(((a + noise) * sensitivity) / quantum) clipped), in order;
    returns the code and whether it hit the range."""
    code = np.rint(((noise * noise_rms + a) * sensitivity) / quantum)
    if code <= -top:
        return -top, 1
    if code >= top - 1:
        return top - 1, 1
    return code, 0


@numba.njit(cache=True, nogil=True)
def _quantise(a, noise, noise_rms, sensitivity, quantum, top, volts, acceleration):  # pragma: no cover
    n_ch, n = a.shape
    clipped = 0
    for j in range(n_ch):
        for k in range(n):
            code, hit = _reading(a[j, k], noise[k, j], noise_rms, sensitivity, quantum, top)
            clipped += hit
            v = code * quantum
            volts[j, k] = v
            acceleration[j, k] = v / sensitivity
    return clipped


@numba.njit(cache=True, nogil=True)
def _draw_quantise(a, rng, noise_rms, sensitivity, quantum, top, volts, acceleration):  # pragma: no cover
    n_ch, n = a.shape
    clipped = 0
    for k in range(n):  # sample-major: the generator's order for a (n, n_ch) draw
        for j in range(n_ch):
            code, hit = _reading(a[j, k], rng.standard_normal(), noise_rms, sensitivity, quantum, top)
            clipped += hit
            v = code * quantum
            volts[j, k] = v
            acceleration[j, k] = v / sensitivity
    return clipped


def quantise(a: np.ndarray, noise: np.ndarray, noise_rms: float, sensitivity: float, quantum: float, top: float,
             volts: np.ndarray, acceleration: np.ndarray) -> int:
    """An accelerometer channel and its DAQ in one pass: noise, sensitivity, rounding, clipping (in place).

    code = clip(rint(((a + noise_rms noise^T) sensitivity) / quantum), -top, top - 1); volts = code
    quantum; acceleration = volts / sensitivity: numpy's element-wise operations in the same order
    (equal to the bit, tested).

    Parameters
    ----------
    a : (n_ch, n) float64
        True accelerations [m/s^2].
    noise : (n, n_ch) float64
        Standard normal draws, sample-major (the generator's order).
    noise_rms, sensitivity, quantum, top : float
        Noise RMS [m/s^2], sensitivity [V/(m/s^2)], ADC step [V], 2^(bits - 1) [-].
    volts, acceleration : (n_ch, n) float64
        Outputs: the readings [V] and in acceleration units [m/s^2].

    Returns
    -------
    int
        Readings that hit the range (code -top or top - 1).
    """
    return int(call_value(_quantise, "quantise", a, noise, noise_rms, sensitivity, quantum, top, volts,
                           acceleration))


def draw_quantise(a: np.ndarray, rng: np.random.Generator, noise_rms: float, sensitivity: float, quantum: float,
                  top: float, volts: np.ndarray, acceleration: np.ndarray) -> int:
    """:func:`quantise` with the noise drawn here from ``rng``: the same readings as
    ``quantise(a, rng.standard_normal((n, n_ch)), ...)`` and the generator left in the same state
    (equal to the bit, tested).

    Parameters
    ----------
    a : (n_ch, n) float64
        True accelerations [m/s^2].
    rng : numpy.random.Generator
        The channels' noise generator; advanced by n * n_ch standard normal draws.
    noise_rms, sensitivity, quantum, top, volts, acceleration :
        As :func:`quantise`.

    Returns
    -------
    int
        Readings that hit the range.
    """
    return int(call_value(_draw_quantise, "draw_quantise", a, rng, noise_rms, sensitivity, quantum, top, volts,
                           acceleration))
