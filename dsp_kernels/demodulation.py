"""Compiled kernels of the phase demodulator: its mixing and low-pass (Eq. 21-22), one pass per block, and
the phase of its phasor (Eq. 23-24)."""

from __future__ import annotations

import math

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


#: :func:`phase_angle` sums the arctangent's series where ``|im| <= SERIES_LIMIT re`` (``re > 0``).
SERIES_LIMIT = 0.0625
# atan(t) = t (1 + C1 z + ... + C6 z^6), z = t^2: with |t| <= 1/16 the next term, z^7 / 15, is below
# 5e-18 of t, far under float64's half ulp (1.1e-16).
_C1, _C2, _C3, _C4, _C5, _C6 = ((-1.0) ** k / (2 * k + 1) for k in range(1, 7))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _phase_angle(re, im, out):  # pragma: no cover
    n = out.size
    # Everywhere the series first: no branch and no call, so the loop is vectorised (a division or an
    # inf/NaN where the series does not hold is overwritten below).
    for k in range(n):
        t = im[k] / re[k]
        z = t * t
        p = ((((_C6 * z + _C5) * z + _C4) * z + _C3) * z + _C2) * z + _C1
        out[k] = t + t * (z * p)
    # libm's atan2 elsewhere: the other quadrants, |im| > re / 16, inf and NaN, and a zero result (the
    # series' sum loses the sign of a zero, and of a quotient that underflowed).
    for k in range(n):
        x = re[k]
        y = im[k]
        if not (x > 0.0 and x < math.inf and abs(y) <= SERIES_LIMIT * x and out[k] != 0.0):
            out[k] = math.atan2(y, x)


def phase_angle(re: np.ndarray, im: np.ndarray, out: np.ndarray) -> None:
    """The argument of the phasors re + i im, ``numpy.arctan2(im, re)`` within 1 ulp (tested), in place.

    The demodulator's phasor -z1 conj(z2) lies near the positive real axis once the meter runs (its
    argument, the phase difference, is a few mrad): there, atan(im / re) is its series to the 13th power
    (:data:`SERIES_LIMIT`), which vectorises, about 5x faster than numpy's ``arctan2``, which has no SIMD
    loop without AVX-512 and calls libm per element. Elsewhere (the drive's start-up, zeros, inf, NaN)
    it is libm's ``atan2``, numpy's own. The two differ from each other in the last bit for about a
    quarter of the steady-state samples.

    Parameters
    ----------
    re, im : (n,) float64, contiguous
        Real and imaginary parts.
    out : (n,) float64, contiguous
        Output: the arguments [rad], in [-pi, pi].
    """
    if not re.shape == im.shape == out.shape or re.ndim != 1:
        raise ValueError(f"re, im and out must be 1-D of one length, got shapes {re.shape}, {im.shape}, {out.shape}")
    call(_phase_angle, "phase_angle", re, im, out)
