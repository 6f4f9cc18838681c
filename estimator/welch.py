"""Streaming Welch estimate of the full cross-spectral matrix (MATLAB ``pwelch``/``cpsd`` settings).

The paper (Section 4.1) estimates every PSD with MATLAB's ``pwelch`` and every transmissibility with
``tfestimate`` on 60 s records, "using a 24k-point symmetric Hanning window". This module reproduces that
estimator as a block processor: samples arrive in blocks of any size, each completed segment is
windowed and transformed once per channel, and the products of all channel pairs are accumulated, so
the whole matrix costs one ``rfft`` per channel per segment.

Conventions (the ones ``scipy.signal.csd`` uses; MATLAB differs as noted):

* segment k covers samples ``[k*hop, k*hop + L)`` with ``hop = L - noverlap``; a trailing partial
  segment is not used (as in both scipy and MATLAB);
* window: symmetric Hann, ``w[n] = 0.5 - 0.5 cos(2 pi n / (L - 1))`` (MATLAB ``hann(L)``,
  ``scipy.signal.windows.hann(L, sym=True)``); no detrending (MATLAB's behaviour, scipy's
  ``detrend=False``);
* one-sided density scaling [unit^2/Hz]: ``G[i, j](f_k) = c_k / (fs sum(w^2)) mean_seg conj(X_i) X_j``
  with ``c_k = 2`` except at DC and (even ``nfft``) Nyquist, where ``c_k = 1``;
* ``G[i, j] = E[conj(X_i) X_j]`` equals ``scipy.signal.csd(x_i, x_j)``; MATLAB's ``cpsd(x_i, x_j)``
  is its complex conjugate, ``cpsd(x_j, x_i)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import fft, signal

from paramdoc import documented, param

#: Window names accepted by :class:`WelchParams` (the paper's window only).
WINDOWS: tuple[str, ...] = ("hann_symmetric",)

#: Segments transformed together: bounds the working memory to about ``SEGMENT_CHUNK * n_channels * nfft``
#: real plus as many complex numbers whatever the block size.
SEGMENT_CHUNK = 16


@documented
@dataclass(frozen=True)
class WelchParams:
    """Settings of the Welch estimator (Section 4.1: MATLAB ``pwelch``/``cpsd``/``tfestimate``).

    Section 4.1: "a 24k-point symmetric Hanning window" on 60 s records at 24 kHz. The paper gives only
    the window, so overlap and nfft are MATLAB's defaults.
    """

    segment_length: int = param(
        24000, "samples", 'Segment (window) length L; the paper\'s "24k-point" window (1 s at 24 kHz).'
    )
    overlap_fraction: float = param(
        0.5, "-",
        "Overlap of consecutive segments as a fraction of L, in [0, 1); noverlap = floor(fraction * L) "
        "samples (MATLAB default: 50 %).",
    )
    nfft: int = param(
        32768, "samples",
        "FFT length, at least L (segments are zero-padded); the bin spacing is fs / nfft. Reading: MATLAB's "
        "default for a 24 000-point window, max(256, 2^nextpow2(L)) = 32 768 (0.732 Hz bins at 24 kHz; the "
        "resolution, ~1 Hz, is set by the window). The other reading, bins of exactly 1 Hz, is nfft = 24000.",
    )
    window: str = param(
        "hann_symmetric", "",
        'Window name; only "hann_symmetric": MATLAB hann(L) = scipy.signal.windows.hann(L, sym=True).',
    )
    def __post_init__(self) -> None:
        if not (isinstance(self.segment_length, int) and self.segment_length >= 2):
            raise ValueError(f"segment_length must be an integer >= 2, got {self.segment_length!r}")
        if not (np.isfinite(self.overlap_fraction) and 0.0 <= self.overlap_fraction < 1.0):
            raise ValueError(f"overlap_fraction must be in [0, 1), got {self.overlap_fraction!r}")
        if not (isinstance(self.nfft, int) and self.nfft >= self.segment_length):
            raise ValueError(f"nfft must be an integer >= segment_length ({self.segment_length}), got {self.nfft!r}")
        if self.window not in WINDOWS:
            raise ValueError(f"window must be one of {WINDOWS}, got {self.window!r}")

    @property
    def noverlap(self) -> int:
        """Samples shared by consecutive segments."""
        return int(np.floor(self.overlap_fraction * self.segment_length))

    @property
    def hop(self) -> int:
        """Samples between the starts of consecutive segments."""
        return self.segment_length - self.noverlap

    def window_samples(self) -> np.ndarray:
        """The window w[n], n = 0 .. L-1."""
        return signal.windows.hann(self.segment_length, sym=True)


@dataclass(frozen=True, eq=False)
class CrossSpectrum:
    """A one-sided cross-spectral density matrix G[i, j](f) = E[conj(X_i) X_j] (scipy ``csd`` order).

    Attributes
    ----------
    f_hz : ndarray, shape (nf,)
        Bin frequencies [Hz], ``k fs / nfft``.
    g : ndarray, shape (n_ch, n_ch, nf), complex
        Cross-spectral densities [unit_i unit_j / Hz]; Hermitian in (i, j).
    n_averages : int
        Number of segments averaged.
    channels : tuple of str
        Channel names, in the order of the first two axes of ``g``.
    fs_hz : float
        Sample rate of the data [Hz].
    params : WelchParams
        The estimator settings (needed e.g. to model the window's leakage).
    """

    f_hz: np.ndarray
    g: np.ndarray
    n_averages: int
    channels: tuple[str, ...]
    fs_hz: float
    params: WelchParams

    def index(self, name: str) -> int:
        """Position of channel ``name``."""
        try:
            return self.channels.index(name)
        except ValueError:
            raise ValueError(f"unknown channel {name!r} (channels: {', '.join(self.channels)})") from None

    def psd(self, name: str) -> np.ndarray:
        """Power spectral density of channel ``name`` [unit^2/Hz] (``scipy.signal.welch``)."""
        i = self.index(name)
        return self.g[i, i].real.copy()

    def csd(self, a: str, b: str) -> np.ndarray:
        """Cross spectral density E[conj(X_a) X_b] [unit_a unit_b / Hz] (``scipy.signal.csd(a, b)``)."""
        return self.g[self.index(a), self.index(b)].copy()


class WelchEstimator:
    """Streaming Welch estimator of the cross-spectral matrix of several channels.

    ``process`` may be called with blocks of any length; the result after any sequence of blocks equals
    ``scipy.signal.csd`` on the concatenated record (with the same window, overlap, nfft and no
    detrending) to rounding. Only the samples of the unfinished segment are kept between calls (fewer
    than ``segment_length`` per channel), plus the accumulated matrix (upper triangle) and a fixed FFT
    work buffer.

    Parameters
    ----------
    params : WelchParams
        Window, overlap and FFT length.
    fs_hz : float
        Sample rate of the stream [Hz] (from the data, not from the configuration).
    channels : tuple of str
        Channel names; ``process`` takes arrays with one row per channel in this order.
    """

    def __init__(self, params: WelchParams, fs_hz: float, channels: tuple[str, ...]) -> None:
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive and finite, got {fs_hz!r}")
        channels = tuple(channels)
        if not channels or not all(isinstance(c, str) and c for c in channels):
            raise ValueError(f"channels must be a non-empty tuple of names, got {channels!r}")
        if len(set(channels)) != len(channels):
            raise ValueError(f"channel names must be unique, got {channels!r}")
        self.params = params
        self.fs_hz = float(fs_hz)
        self.channels = channels
        self._window = params.window_samples()
        n_ch, nf = len(channels), params.nfft // 2 + 1
        self._buf = np.empty((n_ch, params.segment_length))
        self._sum = np.zeros((n_ch, n_ch, nf), dtype=complex)
        self._work: np.ndarray | None = None
        self.reset()

    @property
    def n_averages(self) -> int:
        """Segments accumulated so far."""
        return self._n_seg

    @property
    def n_pending(self) -> int:
        """Samples per channel kept for the unfinished segment (always fewer than ``segment_length``)."""
        return self._n_buf

    def reset(self) -> None:
        """Forget all data: start a new record."""
        self._n_buf = 0
        self._n_seg = 0
        self._sum[...] = 0.0

    def process(self, block: np.ndarray) -> None:
        """Add the next samples of every channel.

        Parameters
        ----------
        block : ndarray, shape (n_channels, n_samples)
            Real samples, one row per channel (in the order of ``channels``); any ``n_samples >= 0``.
        """
        x = np.asarray(block)
        n_ch = len(self.channels)
        if x.ndim != 2 or x.shape[0] != n_ch:
            raise ValueError(f"block must have shape ({n_ch}, n_samples) for channels {self.channels}, got {x.shape}")
        if np.iscomplexobj(x):
            raise ValueError("block must be real-valued, got a complex array")
        x = x.astype(float, copy=False)
        if not np.all(np.isfinite(x)):
            bad = [self.channels[i] for i in np.flatnonzero(~np.all(np.isfinite(x), axis=1))]
            raise ValueError(f"block contains NaN or inf in channel(s) {', '.join(bad)}")
        L, hop = self.params.segment_length, self.params.hop
        n_new = x.shape[1]
        if self._n_buf + n_new < L:  # no segment completes: just keep the samples
            self._buf[:, self._n_buf:self._n_buf + n_new] = x
            self._n_buf += n_new
            return
        data = np.concatenate([self._buf[:, :self._n_buf], x], axis=1) if self._n_buf else x
        n_seg = (data.shape[1] - L) // hop + 1
        frames = sliding_window_view(data, L, axis=1)[:, ::hop][:, :n_seg]  # (n_ch, n_seg, L), a view
        for k0 in range(0, n_seg, SEGMENT_CHUNK):
            self._accumulate(frames[:, k0:k0 + SEGMENT_CHUNK])
        self._n_seg += n_seg
        rest = data[:, n_seg * hop:]  # the unfinished segment: fewer than L samples
        self._buf[:, :rest.shape[1]] = rest
        self._n_buf = rest.shape[1]

    def _accumulate(self, frames: np.ndarray) -> None:
        """Add sum_seg conj(X_i) X_j of the segments ``frames`` (n_ch, k, L) to the upper triangle."""
        n_ch, k, L = frames.shape
        if self._work is None:  # zero-padded FFT input; the tail beyond L stays zero
            self._work = np.zeros((n_ch, SEGMENT_CHUNK, self.params.nfft))
        work = self._work[:, :k]
        np.multiply(frames, self._window, out=work[..., :L])
        spec = fft.rfft(work, axis=-1)  # (n_ch, k, nf)
        for i in range(n_ch):
            self._sum[i, i:] += np.einsum("kf,jkf->jf", spec[i].conj(), spec[i:])

    def _scale(self) -> np.ndarray:
        """One-sided density scaling of the accumulated cross-products, per frequency bin."""
        if self._n_seg == 0:
            raise ValueError(
                f"no complete segment yet: need {self.params.segment_length} samples, have {self._n_buf}"
            )
        nfft = self.params.nfft
        scale = np.full(nfft // 2 + 1, 2.0)
        scale[0] = 1.0
        if nfft % 2 == 0:
            scale[-1] = 1.0
        scale /= self.fs_hz * np.dot(self._window, self._window) * self._n_seg
        return scale

    def auto_spectra(self) -> np.ndarray:
        """The diagonal of :meth:`result`'s ``g``, the auto-spectral densities G_ii (n_channels, n_freq)
        [unit^2/Hz], without forming the whole matrix (the same values to the bit)."""
        scale = self._scale()
        idx = np.arange(len(self.channels))
        return self._sum[idx, idx].real * scale

    def result(self) -> CrossSpectrum:
        """The cross-spectral matrix of everything processed since the last :meth:`reset`."""
        scale = self._scale()
        nfft = self.params.nfft
        upper = np.triu(np.ones((len(self.channels),) * 2, dtype=bool))
        g = np.where(upper[:, :, None], self._sum, np.conj(self._sum.transpose(1, 0, 2))) * scale
        return CrossSpectrum(
            f_hz=fft.rfftfreq(nfft, d=1.0 / self.fs_hz),
            g=g,
            n_averages=self._n_seg,
            channels=self.channels,
            fs_hz=self.fs_hz,
            params=self.params,
        )
