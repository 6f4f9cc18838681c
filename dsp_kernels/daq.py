"""Compiled kernel of an accelerometer channel and its DAQ: noise, sensitivity, rounding, clipping."""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call_value


@numba.njit(cache=True, nogil=True)
def _quantise(a, noise, noise_rms, sensitivity, quantum, top, volts, acceleration):  # pragma: no cover
    n_ch, n = a.shape
    clipped = 0
    for j in range(n_ch):
        for k in range(n):
            # The operations of (round(((a + noise) * sensitivity) / quantum) clipped) * quantum, in order.
            code = np.rint(((noise[k, j] * noise_rms + a[j, k]) * sensitivity) / quantum)
            if code <= -top:
                code = -top
                clipped += 1
            elif code >= top - 1:
                code = top - 1
                clipped += 1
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
