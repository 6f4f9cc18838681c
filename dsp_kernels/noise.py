"""Compiled kernel of additive white noise drawn sample-major from a :class:`~dsp_kernels.normal.NormalStream`
(the casing accelerometers' noise)."""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call
from dsp_kernels.normal import FI, KI, WI, NormalStream, normal_from


@numba.njit(cache=True, nogil=True)
def _add_white_noise(state, ki, wi, fi, rms, x, out):  # pragma: no cover
    n_ch, n = x.shape
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(n):
        for c in range(n_ch):
            z, s0, s1, s2, s3 = normal_from(s0, s1, s2, s3, ki, wi, fi)
            out[c, k] = x[c, k] + rms * z
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3


def add_white_noise(stream: NormalStream, rms: float, x: np.ndarray, out: np.ndarray) -> None:
    """out = x + rms * z.T with z = ``stream.standard_normal((n, n_ch))``, in one pass (in place into ``out``).

    The draws are taken sample-major (every channel of sample k, then sample k + 1), so any block split
    gives the same stream, and each sum x + rms z is the one numpy forms from those draws (tested).

    Parameters
    ----------
    stream : NormalStream
        The noise source (advanced by n_ch * n draws).
    rms : float
        Noise standard deviation per sample [unit of x].
    x : (n_ch, n) float64
        The noise-free signal.
    out : (n_ch, n) float64
        Output (may be ``x`` itself).
    """
    call(_add_white_noise, "add_white_noise", stream.state, KI, WI, FI, rms, x, out)
