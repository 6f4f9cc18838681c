"""Line amplitudes of a periodic multi-sine, measured over whole periods (no window, no leakage).

A periodic signal with N samples per period has, in steady state, its lines exactly on the bins
k = f_k N / fs of the DFT of one whole period. The estimator cuts the record into consecutive whole
periods from its first sample on, transforms each (``rfft``), and keeps per excited line the running
mean and the running scatter (Welford) of the complex amplitudes over the periods. The complex amplitude
convention is the multi-sine's, x(t) = sum_k Re(C_k exp(2 pi i f_k t)), so C_k = 2 X(k) / N.

Per line it then gives the cross-power matrix of the channels, P_k = C_k C_k^H / 2 (mean-square
cross-power, e.g. [(m/s^2)^2]: the line form of Eq. 29 needs it, :func:`estimator.rms_error.rms_from_lines`)
and the noise variance of the mean from the period scatter. Averaging the complex amplitude over periods
(rather than the power) removes the measurement noise's power from P_k as 1/P.

Memory: one period of samples of every channel plus 2 complex numbers per line and channel, independent
of the record length; results do not depend on how the samples arrive in blocks (each period is
transformed on its own, in order). A partial period at the end is left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft


@dataclass(frozen=True)
class LineSpectrum:
    """Measured line amplitudes of a periodic signal.

    Attributes
    ----------
    f_hz : (nl,) array
        Line frequencies [Hz].
    amplitude : (n_ch, nl) complex array
        Mean complex amplitude C_k over the periods [unit of the channel].
    variance : (n_ch, nl) array
        Variance of that mean from the period scatter [unit^2] (NaN with one period).
    n_periods : int
        Whole periods averaged.
    """

    f_hz: np.ndarray
    amplitude: np.ndarray
    variance: np.ndarray
    n_periods: int

    def cross_power(self) -> np.ndarray:
        """P_k[i, j] = C_ik conj(C_jk) / 2 (n_ch, n_ch, nl): mean-square cross-power per line [unit^2]."""
        c = self.amplitude
        return 0.5 * c[:, None, :] * np.conj(c[None, :, :])


class LineSpectrumEstimator:
    """Streaming whole-period DFT at the excited lines.

    Parameters
    ----------
    fs_hz : float
        Sample rate [Hz].
    period_samples : int
        Samples per period N.
    bins : (nl,) int array
        Excited bins k (line frequency k fs / N), strictly increasing, in 1 .. N/2 - 1.
    n_channels : int
        Channels of the blocks given to :meth:`process`.
    """

    def __init__(self, fs_hz: float, period_samples: int, bins, n_channels: int) -> None:
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz}")
        if isinstance(period_samples, bool) or not isinstance(period_samples, int | np.integer) or period_samples < 4:
            raise ValueError(f"period_samples must be an integer >= 4, got {period_samples!r}")
        b = np.asarray(bins)
        if b.ndim != 1 or b.size == 0 or not np.issubdtype(b.dtype, np.integer):
            raise ValueError("bins must be a non-empty 1-D integer array")
        if np.any(np.diff(b) <= 0) or b[0] < 1 or b[-1] >= period_samples // 2:
            raise ValueError(f"bins must increase strictly within 1 .. {period_samples // 2 - 1}")
        if isinstance(n_channels, bool) or not isinstance(n_channels, int) or n_channels < 1:
            raise ValueError(f"n_channels must be a positive integer, got {n_channels!r}")
        self.fs_hz = float(fs_hz)
        self.period_samples = int(period_samples)
        self.bins = b.astype(int)
        self.n_channels = n_channels
        self._buf = np.zeros((n_channels, self.period_samples))
        self._fill = 0
        self._n = 0
        self._mean = np.zeros((n_channels, b.size), dtype=complex)
        self._m2 = np.zeros((n_channels, b.size))

    @property
    def f_hz(self) -> np.ndarray:
        return self.bins * self.fs_hz / self.period_samples

    @property
    def periods_done(self) -> int:
        return self._n

    def process(self, block) -> None:
        """Take the next samples (n_channels, n)."""
        x = np.asarray(block, dtype=float)
        if x.ndim != 2 or x.shape[0] != self.n_channels:
            raise ValueError(f"block must have shape ({self.n_channels}, n), got {x.shape}")
        pos, n = 0, x.shape[1]
        while pos < n:
            m = min(n - pos, self.period_samples - self._fill)
            self._buf[:, self._fill:self._fill + m] = x[:, pos:pos + m]
            self._fill += m
            pos += m
            if self._fill == self.period_samples:
                self._add_period(fft.rfft(self._buf, axis=1)[:, self.bins] * (2.0 / self.period_samples))
                self._fill = 0

    def _add_period(self, c: np.ndarray) -> None:
        self._n += 1
        delta = c - self._mean
        self._mean += delta / self._n
        self._m2 += np.real(np.conj(delta) * (c - self._mean))

    def result(self) -> LineSpectrum:
        """The mean line amplitudes so far (ValueError before the first whole period)."""
        if self._n == 0:
            raise ValueError("no whole period measured yet")
        var = self._m2 / (self._n - 1) / self._n if self._n > 1 else np.full(self._m2.shape, np.nan)
        return LineSpectrum(f_hz=self.f_hz, amplitude=self._mean.copy(), variance=var, n_periods=self._n)
