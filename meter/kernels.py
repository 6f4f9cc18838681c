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
:data:`COMPILE_NOTICE_AFTER_S`, a WARNING log line says so. :data:`first_call_s` is that first call's
duration [s] (compile or cache load), for the benchmarks.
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

#: Duration of this process's first call of :func:`modal_recursion` [s] (None before it).
first_call_s: float | None = None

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
    global first_call_s
    if first_call_s is None:
        with _first_lock:
            if first_call_s is None:
                notice = threading.Timer(COMPILE_NOTICE_AFTER_S, log.warning,
                                         ("compiling the modal-recursion kernel (numba; first run after an "
                                          "install, cached on disk for the next runs) ...",))
                notice.daemon = True
                t0 = time.perf_counter()
                notice.start()
                try:
                    _modal_recursion(p, q, w, z)
                finally:
                    notice.cancel()
                first_call_s = time.perf_counter() - t0
                return
    _modal_recursion(p, q, w, z)
