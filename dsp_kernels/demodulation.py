"""Compiled kernel of the phase demodulator's mixing and low-pass (Eq. 21-22), one pass per block."""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call


@numba.njit(cache=True, nogil=True)
def _mix_lowpass(s, sin_theta, cos_theta, sos, zi, out):  # pragma: no cover
    n_sections = sos.shape[0]
    n = s.shape[1]
    for c in range(4):
        sensor = s[c // 2]
        ref = sin_theta if c % 2 == 0 else cos_theta
        for k in range(n):
            # sosfilt's section recursion, term by term in its order (equal to the bit, tested).
            x = sensor[k] * (2.0 * ref[k])
            for j in range(n_sections):
                y = sos[j, 0] * x + zi[j, c, 0]
                zi[j, c, 0] = sos[j, 1] * x - sos[j, 4] * y + zi[j, c, 1]
                zi[j, c, 1] = sos[j, 2] * x - sos[j, 5] * y
                x = y
            out[c, k] = x


def mix_lowpass(s: np.ndarray, sin_theta: np.ndarray, cos_theta: np.ndarray, sos: np.ndarray, zi: np.ndarray,
                out: np.ndarray) -> None:
    """The demodulator's mixing and low-pass in one pass (Eq. 21-22), in place.

    Channels c = 0..3 are s1 2 sin(theta), s1 2 cos(theta), s2 2 sin(theta), s2 2 cos(theta), each
    filtered by the second-order sections ``sos`` with the states ``zi`` as
    ``scipy.signal.sosfilt(sos, mixed, axis=-1, zi=zi)`` does (the same arithmetic, equal to the bit).

    Parameters
    ----------
    s : (2, n) float64
        Sensor signals s1, s2 [m].
    sin_theta, cos_theta : (n,) float64
        sin and cos of the reference phase theta.
    sos : (n_sections, 6) float64
        Low-pass sections (a0 = 1).
    zi : (n_sections, 4, 2) float64
        Filter states (in/out), ``sosfilt``'s layout for a (4, n) input along the last axis.
    out : (4, n) float64
        Output: the filtered mixer channels [m].
    """
    call(_mix_lowpass, "mix_lowpass", s, sin_theta, cos_theta, sos, zi, out)
