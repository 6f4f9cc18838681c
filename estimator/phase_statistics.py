"""Delta-phi statistics of a run: a streaming mean and RMS deviation, and a sinusoid's amplitude from a PSD.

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


def line_amplitude(spectrum: CrossSpectrum, channel: str, f_line_hz: float) -> float:
    """Amplitude of a sinusoid at ``f_line_hz`` [Hz] from its PSD: sqrt(2 x power within +-LINE_HALF_BAND_HZ).

    The Hann window's main lobe is +-2 bins of its 1/L resolution wide; the band holds it whole. The result
    is in the channel's unit (m for ``y_act``).
    """
    f = spectrum.f_hz
    keep = np.abs(f - f_line_hz) <= LINE_HALF_BAND_HZ
    return float(np.sqrt(2.0 * np.trapezoid(spectrum.psd(channel)[keep], f[keep])))
