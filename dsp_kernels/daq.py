"""Compiled kernels of an accelerometer channel and its DAQ: noise, sensitivity, rounding, clipping.

:func:`quantise` takes the noise draws as an array; :func:`draw_quantise` draws them itself from the
channels' :class:`~dsp_kernels.normal.NormalStream`, the same stream as its ``standard_normal((n, n_ch))``,
without the (n, n_ch) temporary. Both run the same per-reading code.

The kernels run without the GIL: a stream passed here must not be drawn from by another thread meanwhile
(each sensor array owns its own).
"""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call_value
from dsp_kernels.normal import FI, KI, WI, NormalStream, normal_from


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
def _draw_quantise(a, state, ki, wi, fi, noise_rms, sensitivity, quantum, top, volts,
                   acceleration):  # pragma: no cover
    n_ch, n = a.shape
    clipped = 0
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(n):  # sample-major: the stream's order for a (n, n_ch) draw
        for j in range(n_ch):
            z, s0, s1, s2, s3 = normal_from(s0, s1, s2, s3, ki, wi, fi)
            code, hit = _reading(a[j, k], z, noise_rms, sensitivity, quantum, top)
            clipped += hit
            v = code * quantum
            volts[j, k] = v
            acceleration[j, k] = v / sensitivity
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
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


def draw_quantise(a: np.ndarray, stream: NormalStream, noise_rms: float, sensitivity: float, quantum: float,
                  top: float, volts: np.ndarray, acceleration: np.ndarray) -> int:
    """:func:`quantise` with the noise drawn here from ``stream``: the same readings as
    ``quantise(a, stream.standard_normal((n, n_ch)), ...)`` and the stream left in the same state
    (equal to the bit, tested).

    Parameters
    ----------
    a : (n_ch, n) float64
        True accelerations [m/s^2].
    stream : NormalStream
        The channels' noise source; advanced by n * n_ch standard normal draws.
    noise_rms, sensitivity, quantum, top, volts, acceleration :
        As :func:`quantise`.

    Returns
    -------
    int
        Readings that hit the range.
    """
    return int(call_value(_draw_quantise, "draw_quantise", a, stream.state, KI, WI, FI, noise_rms, sensitivity,
                          quantum, top, volts, acceleration))
