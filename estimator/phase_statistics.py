"""Delta-phi statistics of a run: a streaming mean and RMS deviation, the RMS's random error from batches,
and a sinusoid's amplitude from a PSD.

Table 2's "measured" column is the RMS deviation of Delta-phi over a record; the record arrives in blocks
of any size. :class:`StreamingMoments` keeps the count, sum and sum of squares of the samples *relative
to the first sample* (shifted data): Delta-phi has a mean of order 1e-3 rad and a spread of order 1e-4 rad,
so unshifted sums would lose most digits of the variance to cancellation. With the shift the result does
not depend on how the record is split into blocks, up to rounding (~1e-15 relative).
"""

from __future__ import annotations

import numpy as np

from estimator.welch import CrossSpectrum

#: Half-width of the band around a line whose PSD gives its amplitude [Hz]: the Hann main lobe is +-2 Hz
#: wide at 1 s segments, and disturbance power inside +-3 Hz is ~1e-3 of the drive line's.
LINE_HALF_BAND_HZ = 3.0


class StreamingMoments:
    """Mean and RMS deviation (population standard deviation) of a stream of samples, block by block.

    ``update(values)`` takes any number of samples (none is fine); :attr:`mean` and :attr:`std` are NaN
    until the first sample.
    """

    def __init__(self) -> None:
        self._shift: float | None = None
        self.n = 0
        self._sum = 0.0
        self._sum2 = 0.0

    def update(self, values: np.ndarray) -> None:
        """Add the samples ``values`` (1-D, any length) [unit of the samples]."""
        values = np.asarray(values, dtype=float)
        if not values.size:
            return
        if self._shift is None:
            self._shift = float(values[0])
        d = values - self._shift
        self.n += d.size
        self._sum += float(d.sum())
        self._sum2 += float(d @ d)

    @property
    def mean(self) -> float:
        """Mean of the samples so far [unit of the samples]; NaN before the first."""
        if not self.n:
            return float("nan")
        return self._sum / self.n + self._shift

    @property
    def std(self) -> float:
        """RMS deviation from the mean, sqrt(mean((x - mean)^2)) [unit of the samples]; NaN before the first."""
        if not self.n:
            return float("nan")
        m = self._sum / self.n
        return float(np.sqrt(max(self._sum2 / self.n - m**2, 0.0)))


class BatchedVariance:
    """The random error of a record's RMS deviation from the scatter of its batches (batch means).

    The record is cut into consecutive batches of ``batch_samples`` sample indices from ``origin`` on
    (for a multi-sine run, its whole periods: the disturbance's share of every batch's variance is then
    the same, and only noise scatters). Each batch's variance about the record's mean, v_k, is kept;
    the normalised random error of the RMS is then

        eps = std(v_k) / (2 sqrt(K) mean(v_k))

    over the K complete batches (half the mean-square's, as the RMS is its square root): the lab's
    estimate, from the signal alone, of what Bendat and Piersol's 1 / (2 sqrt(B_s T)) predicts.
    Samples come with their absolute indices (Delta-phi may be decimated), in blocks of any size; the
    result does not depend on the split (up to rounding). Memory: three numbers per batch.
    """

    def __init__(self, batch_samples: int, origin: int = 0) -> None:
        if batch_samples < 1:
            raise ValueError(f"batch_samples must be >= 1, got {batch_samples}")
        self.batch = int(batch_samples)
        self.origin = int(origin)
        self._shift: float | None = None
        self._n: dict[int, int] = {}
        self._s1: dict[int, float] = {}
        self._s2: dict[int, float] = {}

    def update(self, index: np.ndarray, values: np.ndarray) -> None:
        """Add ``values`` [unit] taken at the absolute sample indices ``index`` (1-D, same length, increasing)."""
        values = np.asarray(values, dtype=float)
        if not values.size:
            return
        if self._shift is None:
            self._shift = float(values[0])
        d = values - self._shift
        k = (np.asarray(index, dtype=np.int64) - self.origin) // self.batch
        edges = np.flatnonzero(np.diff(k)) + 1
        for lo, hi in zip(np.r_[0, edges], np.r_[edges, k.size], strict=True):
            b, seg = int(k[lo]), d[lo:hi]
            self._n[b] = self._n.get(b, 0) + seg.size
            self._s1[b] = self._s1.get(b, 0.0) + float(seg.sum())
            self._s2[b] = self._s2.get(b, 0.0) + float(seg @ seg)

    def batch_variances(self) -> np.ndarray:
        """v_k of the complete batches (those with the most samples, less one for decimation) [unit^2]."""
        if not self._n:
            return np.zeros(0)
        ks = sorted(self._n)
        n = np.array([self._n[k] for k in ks], dtype=float)
        s1 = np.array([self._s1[k] for k in ks])
        s2 = np.array([self._s2[k] for k in ks])
        mean = s1.sum() / n.sum()
        complete = n >= n.max() - 1
        return ((s2 - 2 * mean * s1 + n * mean**2) / n)[complete]

    @property
    def rms_relative_uncertainty(self) -> float:
        """eps [-] from the complete batches; NaN with fewer than two."""
        v = self.batch_variances()
        if v.size < 2 or not np.mean(v) > 0:
            return float("nan")
        return float(np.std(v, ddof=1) / (2.0 * np.sqrt(v.size) * np.mean(v)))


def line_amplitude(spectrum: CrossSpectrum, channel: str, f_line_hz: float) -> float:
    """Amplitude of a sinusoid at ``f_line_hz`` [Hz] from its PSD: sqrt(2 x power within +-LINE_HALF_BAND_HZ).

    The Hann window's main lobe is +-2 bins of its 1/L resolution wide; the band holds it whole. The result
    is in the channel's unit (m for ``y_act``).
    """
    f = spectrum.f_hz
    keep = np.abs(f - f_line_hz) <= LINE_HALF_BAND_HZ
    return float(np.sqrt(2.0 * np.trapezoid(spectrum.psd(channel)[keep], f[keep])))
