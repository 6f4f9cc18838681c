"""Stationary Gaussian drive with a given spectral density matrix: Smallwood's time-domain randomisation.

A drive SDM ``S_D(f_k)`` (n_lines, 6, 6) on the lines ``f_k = k fs / N`` of a frame of N samples is
factorised ``S_D = L L^H`` (:func:`psd_factor`: eigen-decomposition, negative eigenvalues clipped, so a
rank-deficient or slightly indefinite matrix is handled). Frame j is one period of the random-phase
multi-sine with line vectors ``X_k = sqrt(N fs / 2) L_k u_k``, ``u_k`` six independent unit phasors
``exp(j theta)`` (a new draw per frame from the seed and j), so that ``E[X_k X_k^H]`` is
``S_D (N fs / 2)``: the line power is ``S_D df`` (the one-sided line convention of
:mod:`vibration_control.spec`). Random phases of constant magnitude, not complex Gaussian lines: the same
SDM, but a frame's line powers scatter less, and so do the estimates (0.52 instead of 0.60 dB RMS line
error over 99 averages in the tests); each frame is Gaussian by the central limit theorem over its lines.
Each frame is multiplied by the half-sine window ``w[n] = sin(pi (n + 1/2) / N)`` and the frames,
starting every ``N / 2`` samples, are added: since ``w[n]^2 + w[n + N/2]^2 = 1``, the sum has the frames'
variance at every sample, and as a sum of independent frames it is a stationary Gaussian signal
(Smallwood's time-domain randomisation; Smallwood and Paez, "A frequency domain method for the
generation of partially coherent normal stationary time domain signals", 1993) whose SDM is ``S_D``
smoothed by the window's spectral kernel (main lobe +-1.5 lines, second moment ``(df / 2)^2``).

Frames are aligned to absolute sample indices (frame j covers ``[start + j N/2, start + j N/2 + N)``),
so any sample's value depends only on the two frames that cover it, not on when it is computed.
"""

from __future__ import annotations

import numpy as np
from scipy import fft


def project_psd(s: np.ndarray) -> np.ndarray:
    """The nearest (Frobenius) positive semi-definite Hermitian matrices to ``s`` (..., m, m)."""
    h = 0.5 * (s + np.conj(np.swapaxes(s, -1, -2)))
    w, v = np.linalg.eigh(h)
    return (v * np.maximum(w, 0.0)[..., None, :]) @ np.conj(np.swapaxes(v, -1, -2))


def psd_factor(s: np.ndarray) -> np.ndarray:
    """A factor L (..., m, m) with ``L L^H`` the positive semi-definite part of Hermitian ``s``.

    ``L = V sqrt(max(Lambda, 0))`` from the eigen-decomposition ``s = V Lambda V^H``: unlike a Cholesky
    factor it exists for a singular matrix (e.g. a single-direction or fully coherent target).
    """
    h = 0.5 * (s + np.conj(np.swapaxes(s, -1, -2)))
    w, v = np.linalg.eigh(h)
    return v * np.sqrt(np.maximum(w, 0.0))[..., None, :]


class FrameRandomiser:
    """Windowed random frames of a drive SDM and their overlap-add on an absolute sample grid.

    Parameters
    ----------
    frame_samples : int
        Frame length N (even) [samples]; the lines are ``k fs / N``.
    bins : ndarray of int, shape (n_lines,)
        Lines k of the SDM, within (0, N/2).
    fs_hz : float
        Sample rate [Hz].
    seed : int
        Seed of the frames' draws (frame j draws from ``SeedSequence([seed, j])``).
    start : int
        Absolute sample index at which frame 0 begins.
    """

    def __init__(self, frame_samples: int, bins: np.ndarray, fs_hz: float, seed: int, start: int) -> None:
        n = int(frame_samples)
        if n < 4 or n % 2:
            raise ValueError(f"the frame length must be an even number of samples >= 4, got {frame_samples}")
        self.n = n
        self.hop = n // 2
        self.bins = np.asarray(bins, dtype=int)
        self.fs_hz = float(fs_hz)
        self.seed = int(seed)
        self.start = int(start)
        self.window = np.sin(np.pi * (np.arange(n) + 0.5) / n)
        self._scale = np.sqrt(n * self.fs_hz / 2.0)

    def frame_start(self, j: int) -> int:
        """First sample of frame j."""
        return self.start + j * self.hop

    def frames_covering(self, a: int, b: int) -> range:
        """Frames j >= 0 that overlap samples ``[a, b)``."""
        lo = max(0, -(-(a - self.start - self.n + 1) // self.hop))
        hi = (b - 1 - self.start) // self.hop
        return range(lo, hi + 1)

    def synthesise(self, j: int, factor: np.ndarray) -> np.ndarray:
        """Frame j (6, N), windowed, for the SDM factor ``factor`` (n_lines, 6, 6) [drive units]."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(j)]))
        m = factor.shape[-1]
        xi = np.exp(2j * np.pi * rng.random((self.bins.size, m)))
        spec = np.zeros((factor.shape[1], self.n // 2 + 1), dtype=complex)
        spec[:, self.bins] = self._scale * np.einsum("kij,kj->ik", factor, xi)
        return fft.irfft(spec, n=self.n, axis=-1) * self.window

    def add(self, out: np.ndarray, a: int, j: int, frame: np.ndarray) -> None:
        """Add the part of frame j inside ``out``'s samples ``[a, a + out.shape[1])``."""
        s = self.frame_start(j)
        lo, hi = max(a, s), min(a + out.shape[1], s + self.n)
        if lo < hi:
            out[:, lo - a:hi - a] += frame[:, lo - s:hi - s]
