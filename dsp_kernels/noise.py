"""Compiled kernel of additive white noise drawn sample-major from a numpy Generator (sensor and accelerometer noise)."""

from __future__ import annotations

import numba
import numpy as np

from dsp_kernels.compiled import call


@numba.njit(cache=True, nogil=True)
def _add_white_noise(rng, rms, x, out):  # pragma: no cover
    n_ch, n = x.shape
    for k in range(n):
        for c in range(n_ch):
            out[c, k] = x[c, k] + rms * rng.standard_normal()


def add_white_noise(rng: np.random.Generator, rms: float, x: np.ndarray, out: np.ndarray) -> None:
    """out = x + rms * standard_normal((n, n_ch)).T from ``rng``, in one pass (in place into ``out``).

    numba's ``Generator.standard_normal`` is numpy's algorithm on the same bit generator, so the draws,
    their order (sample-major: every channel of sample k, then sample k + 1) and each sum
    x + rms z are numpy's to the bit (tested); any block split gives the same stream.

    Parameters
    ----------
    rng : numpy.random.Generator
        The noise generator (advanced by n_ch * n draws).
    rms : float
        Noise standard deviation per sample [unit of x].
    x : (n_ch, n) float64
        The noise-free signal.
    out : (n_ch, n) float64
        Output (may be ``x`` itself).
    """
    call(_add_white_noise, "add_white_noise", rng, rms, x, out)


@numba.njit(cache=True, nogil=True)
def _standard_normal_into(rng, out):  # pragma: no cover
    flat = out.reshape(out.size)
    for k in range(flat.size):
        flat[k] = rng.standard_normal()


def standard_normal_into(rng: np.random.Generator, out: np.ndarray) -> None:
    """Fill the C-contiguous ``out`` with ``rng``'s standard normal draws in C order, in place: the values
    of ``rng.standard_normal(out.shape)`` to the bit (numba's ``Generator`` runs numpy's algorithm on the same
    bit generator; tested), without numpy's per-call overhead."""
    if not out.flags.c_contiguous:
        raise ValueError("out must be C-contiguous")
    call(_standard_normal_into, "standard_normal_into", rng, out)
