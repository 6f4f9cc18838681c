"""Samples of a periodic waveform by contiguous slices (a drive is one period repeated)."""

from __future__ import annotations

import numpy as np


def periodic_copy(period: np.ndarray, start: int, out: np.ndarray) -> None:
    """``out[:, j] = period[:, (start + j) % N]`` for every column j, as contiguous slice copies.

    The same values as fancy indexing with ``np.arange(start, start + n) % N``, without building the
    index array (the drive is read for every block of the feedback loop).

    Parameters
    ----------
    period : (c, N) array
        One period of the waveform.
    start : int
        Absolute index of the first sample to copy (>= 0).
    out : (c, n) array
        Filled in place.
    """
    n_period = period.shape[-1]
    j, p, n = 0, start % n_period, out.shape[-1]
    while j < n:
        m = min(n - j, n_period - p)
        out[:, j:j + m] = period[:, p:p + m]
        j += m
        p = 0
