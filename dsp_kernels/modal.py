"""Compiled kernels of the exact-ZOH modal recursions, shared by the meter's and the platform's simulators.

Both simulators diagonalise their state space and run one first-order recursion per mode,

    q_i[k+1] = p_i q_i[k] + w_i[k],

where w_i already holds the ZOH gain times the modal input. :func:`scipy.signal.lfilter` runs one
mode per call (and complex modes ~50x slower than real ones); these kernels run every mode of a block in
one call, without the GIL (so a node's transport threads keep running meanwhile). Each is the one
implementation of its recursion; ``tests/dsp_kernels/`` checks them against ``lfilter``.
"""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call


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
    call(_modal_recursion, "modal_recursion", p, q, w, z)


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
    call(_real_sections, "real_modal_sections", real_b1, real_a1, zi_real, num_r, num_i, den, zi_a, zi_b, w, z)
