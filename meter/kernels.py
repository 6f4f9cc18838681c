"""Compiled kernel of the exact-ZOH modal recursions (numba), shared by the meter's and the platform's simulators.

Both simulators diagonalise their state space and run one first-order recursion per mode,

    q_i[k+1] = p_i q_i[k] + w_i[k],

where w_i already holds the ZOH gain times the modal input. :func:`scipy.signal.lfilter` runs one
mode per call (and complex modes ~50x slower than real ones); this kernel runs every mode of a block in
one call, without the GIL (so a node's transport threads keep running meanwhile), and writes the state
before each sample's input (the output of :func:`scipy.signal.lfilter` with ``b = [0, 1]``,
``a = [1, -p]``). It is the one implementation of the recursion; ``tests/meter/test_kernels.py`` checks
it against ``lfilter``.

The compiled code is cached on disk (numba ``cache=True``, next to this file or in numba's user cache
directory). The first call after an install compiles it (a few seconds); while that takes longer than
:data:`COMPILE_NOTICE_AFTER_S`, a WARNING log line says so. :data:`first_call_s` holds each kernel's first-call duration in
this process [s] (compile or cache load), for the benchmarks.
"""

from __future__ import annotations

import logging
import threading
import time

import numba
import numpy as np

log = logging.getLogger(__name__)

#: A first call still running after this long [s] is compiling, not loading the cache: say so.
COMPILE_NOTICE_AFTER_S = 0.5

#: Duration of each kernel's first call in this process [s], by kernel name (compile or cache load).
first_call_s: dict[str, float] = {}

_first_lock = threading.Lock()


@numba.njit(cache=True, nogil=True)
def _modal_recursion(p: np.ndarray, q: np.ndarray, w: np.ndarray, z: np.ndarray) -> None:  # pragma: no cover
    m = p.size
    n = w.shape[1]
    for i in range(m):
        pr, pi = p[i].real, p[i].imag
        qr, qi = q[i].real, q[i].imag
        for k in range(n):
            z[i, k] = qr
            z[m + i, k] = qi
            qr, qi = (pr * qr - pi * qi) + w[i, k], (pr * qi + pi * qr) + w[m + i, k]
        q[i] = complex(qr, qi)


def _call(kernel, name: str, *args) -> None:
    """Call ``kernel``; its first call in this process is timed, and announced while it compiles."""
    _call_value(kernel, name, *args)


def _call_value(kernel, name: str, *args):
    """:func:`_call` returning the kernel's value."""
    if name not in first_call_s:
        with _first_lock:
            if name not in first_call_s:
                notice = threading.Timer(COMPILE_NOTICE_AFTER_S, log.warning,
                                         (f"preparing the compiled kernel {name} (numba compiles it on the first "
                                          "run after an install, a few seconds; cached on disk for the next "
                                          "runs) ...",))
                notice.daemon = True
                t0 = time.perf_counter()
                notice.start()
                try:
                    value = kernel(*args)
                finally:
                    notice.cancel()
                first_call_s[name] = time.perf_counter() - t0
                return value
    return kernel(*args)


def modal_recursion(p: np.ndarray, q: np.ndarray, w: np.ndarray, z: np.ndarray) -> None:
    """Run q_i[k+1] = p_i q_i[k] + w_i[k] for every mode over one block, in place.

    Parameters
    ----------
    p : ndarray, shape (m,), complex128
        Discrete poles p_i = exp(lambda_i dt) [-].
    q : ndarray, shape (m,), complex128
        Modal states before the block; overwritten with the states after it.
    w : ndarray, shape (2m, n), float64, C-contiguous
        Modal inputs (ZOH gain included): real parts in rows 0..m-1, imaginary parts in rows m..2m-1.
    z : ndarray, shape (2m, n), float64, C-contiguous
        Output: the states q_i[k] before sample k's input, real parts then imaginary parts.
    """
    _call(_modal_recursion, "modal_recursion", p, q, w, z)


@numba.njit(cache=True, nogil=True)
def _real_sections(real_b1, real_a1, zi_real, num_r, num_i, den, zi_a, zi_b, w, z):  # pragma: no cover
    nr = real_b1.size
    npair = den.shape[0]
    n = w.shape[1]
    # The difference equations of lfilter's transposed direct form II, term by term in its order, so
    # the result is lfilter's to the bit: y = d0 + b0 x; d0 = d1 + x b1 - y a1; d1 = x b2 - y a2.
    for j in range(nr):
        b1, a1, d0 = real_b1[j], real_a1[j], zi_real[j]
        for k in range(n):
            x = w[j, k]
            y = d0 + 0.0 * x
            d0 = x * b1 - y * a1
            z[j, k] = y
        zi_real[j] = d0
    for j in range(npair):
        a1, a2 = den[j, 1], den[j, 2]
        rb0, rb1, rb2 = num_r[j, 0], num_r[j, 1], num_r[j, 2]
        ib0, ib1, ib2 = num_i[j, 0], num_i[j, 1], num_i[j, 2]
        ar0, ar1, ai0, ai1 = zi_a[j, 0, 0], zi_a[j, 0, 1], zi_a[j, 1, 0], zi_a[j, 1, 1]
        br0, br1, bi0, bi1 = zi_b[j, 0, 0], zi_b[j, 0, 1], zi_b[j, 1, 0], zi_b[j, 1, 1]
        for k in range(n):
            xr = w[nr + j, k]
            xi = w[nr + npair + j, k]
            yar = ar0 + rb0 * xr
            ar0 = ar1 + xr * rb1 - yar * a1
            ar1 = xr * rb2 - yar * a2
            yai = ai0 + rb0 * xi
            ai0 = ai1 + xi * rb1 - yai * a1
            ai1 = xi * rb2 - yai * a2
            ybr = br0 + ib0 * xr
            br0 = br1 + xr * ib1 - ybr * a1
            br1 = xr * ib2 - ybr * a2
            ybi = bi0 + ib0 * xi
            bi0 = bi1 + xi * ib1 - ybi * a1
            bi1 = xi * ib2 - ybi * a2
            z[nr + j, k] = yar - ybi
            z[nr + npair + j, k] = yai + ybr
        zi_a[j, 0, 0], zi_a[j, 0, 1], zi_a[j, 1, 0], zi_a[j, 1, 1] = ar0, ar1, ai0, ai1
        zi_b[j, 0, 0], zi_b[j, 0, 1], zi_b[j, 1, 0], zi_b[j, 1, 1] = br0, br1, bi0, bi1


def real_modal_sections(real_b1, real_a1, zi_real, num_r, num_i, den, zi_a, zi_b, w, z) -> None:
    """Modal recursions of a real system as real filters, all modes of a block in one call, in place.

    Real poles: ``lfilter([0, b1], [1, a1])`` on row j of ``w``; conjugate pairs (j-th of ``npair``):
    the pair's complex recursion as real second-order filters with the denominator ``den[j]``,
    ``A = num_r[j] / den[j]`` and ``B = num_i[j] / den[j]`` on the rows (w_r, w_i) = (w[nr + j],
    w[nr + npair + j]); Re z = A w_r - B w_i, Im z = A w_i + B w_r (:class:`stewart.zoh.ModalZOH`).
    The same arithmetic as :func:`scipy.signal.lfilter` on each row (equal to the bit, tested).

    Parameters
    ----------
    real_b1, real_a1 : (nr,) float64
        Numerator b1 and denominator a1 of each real pole's filter.
    zi_real : (nr,) float64
        Their states (in/out).
    num_r, num_i, den : (npair, 3) float64
        Numerators and denominator of each pair.
    zi_a, zi_b : (npair, 2, 2) float64
        States of the A and B filters per pair, row (w_r, w_i) by delay (in/out).
    w : (nr + 2 npair, n) float64
        Modal inputs.
    z : (nr + 2 npair, n) float64
        Output: real modes, then the pairs' real parts, then their imaginary parts.
    """
    _call(_real_sections, "real_modal_sections", real_b1, real_a1, zi_real, num_r, num_i, den, zi_a, zi_b, w, z)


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
    _call(_mix_lowpass, "mix_lowpass", s, sin_theta, cos_theta, sos, zi, out)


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
    return int(_call_value(_quantise, "quantise", a, noise, noise_rms, sensitivity, quantum, top, volts,
                           acceleration))
