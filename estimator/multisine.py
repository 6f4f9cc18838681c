"""Random-phase periodic multi-sines for MIMO FRF measurement (Pintelon & Schoukens, Ch. 2 and 3).

One period of N samples holds the lines ``k fs / N`` for the excited bins k, all of equal amplitude and
random phase. For n_in inputs the realisations come in groups of n_in ("orthogonal multi-sines"): in
group g, realisation r = g n_in + c gives input i the line spectrum

    U_i^(r)(k) = A exp(j phi_{g,i,k}) T[i, c],   T[i, c] = exp(-2 pi j i c / n_in),

with fresh uniform phases phi per group. Within a group the n_in x n_in realisation matrix is then
``diag(A exp(j phi)) T``, a scaled unitary matrix, so the inputs separate with the best possible
condition number; different groups give independent realisations of the nonlinear distortion.
A trailing incomplete group is still built the same way (its columns stay orthogonal).
"""

from __future__ import annotations

import numpy as np
from scipy import fft


def orthogonal_multisine(
    n_in: int,
    period_samples: int,
    excited_bins: np.ndarray,
    n_realisations: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Periods of orthogonal random-phase multi-sines, unit RMS per input.

    Parameters
    ----------
    n_in : int
        Number of inputs.
    period_samples : int
        Period N [samples]; the line spacing is ``fs / N``.
    excited_bins : ndarray of int, shape (n_lines,)
        DFT bins k of the excited lines, ``0 < k < N / 2``.
    n_realisations : int
        Number of phase realisations R (>= n_in to separate the inputs).
    rng : numpy.random.Generator
        Source of the random phases.

    Returns
    -------
    ndarray, shape (R, n_in, N)
        One period of every input in every realisation [unit RMS]; repeat it for steady state.
    """
    bins = _check_bins(excited_bins, period_samples)
    spec = np.zeros((n_realisations, n_in, period_samples // 2 + 1), dtype=complex)
    spec[:, :, bins] = orthogonal_phases(n_in, bins.size, n_realisations, rng)
    x = fft.irfft(spec, n=period_samples, axis=-1)
    return x / np.sqrt(np.mean(x**2, axis=-1, keepdims=True))


def orthogonal_phases(n_in: int, n_lines: int, n_realisations: int, rng: np.random.Generator) -> np.ndarray:
    """Unit-modulus line spectra of orthogonal random-phase realisations (the module docstring's
    ``exp(j phi_{g,i,k}) T[i, c]``), e.g. to shape a multi-sine target by line amplitudes.

    Parameters
    ----------
    n_in : int
        Number of inputs.
    n_lines : int
        Number of excited lines.
    n_realisations : int
        Number of phase realisations R.
    rng : numpy.random.Generator
        Source of the random phases (drawn as :func:`orthogonal_multisine` draws them).

    Returns
    -------
    ndarray, shape (R, n_in, n_lines), complex
        ``|entry| = 1``; within a group of n_in realisations the (n_in x n_in) matrix of each line is
        ``sqrt(n_in)`` times a unitary matrix.
    """
    if not (isinstance(n_in, int) and n_in >= 1):
        raise ValueError(f"n_in must be a positive integer, got {n_in!r}")
    if not (isinstance(n_realisations, int) and n_realisations >= 1):
        raise ValueError(f"n_realisations must be a positive integer, got {n_realisations!r}")
    c = np.arange(n_in)
    t = np.exp(-2j * np.pi * np.outer(c, c) / n_in)  # unitary up to sqrt(n_in)
    out = np.empty((n_realisations, n_in, n_lines), dtype=complex)
    for r in range(n_realisations):
        _, col = divmod(r, n_in)
        if col == 0:
            phase = np.exp(2j * np.pi * rng.random((n_in, n_lines)))
        out[r] = phase * t[:, col][:, None]
    return out


def _check_bins(excited_bins: np.ndarray, period_samples: int) -> np.ndarray:
    """Validated excited bins (strictly increasing integers inside (0, N/2))."""
    if not (isinstance(period_samples, int) and period_samples >= 4):
        raise ValueError(f"period_samples must be an integer >= 4, got {period_samples!r}")
    bins = np.asarray(excited_bins)
    if bins.ndim != 1 or bins.size == 0 or not np.issubdtype(bins.dtype, np.integer):
        raise ValueError(f"excited_bins must be a non-empty 1-D integer array, got {excited_bins!r}")
    if np.any(np.diff(bins) <= 0) or bins[0] <= 0 or 2 * bins[-1] >= period_samples:
        raise ValueError(f"excited_bins must increase strictly within (0, period_samples / 2 = "
                         f"{period_samples / 2}), got {bins[0]}..{bins[-1]}")
    return bins.astype(int)
