"""Fractional-octave bands on a line grid, and the dB error of measured line powers in them.

Base-2 1/6-octave bands (IEC 61260 style): centres ``f_c = 1000 * 2^(n / 6)`` Hz, edges
``f_c * 2^(-+1/12)``. A band's level is the sum of its lines' powers, so its dB error
``10 log10(sum |Y|^2 / sum |T|^2)`` is the error of the band-integrated PSD, as a controller's display
compares it with the specification.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Bands per octave of the abort and tolerance checks (issue 9: 1/6-octave bands).
BANDS_PER_OCTAVE = 6


@dataclass(frozen=True, eq=False)
class Bands:
    """Fractional-octave bands holding at least one line of a grid.

    Attributes
    ----------
    low_hz, high_hz : ndarray, shape (n_bands,)
        Band edges [Hz] (clipped to the range the bands were made for).
    index : ndarray of int, shape (n_lines,)
        Band of each line, -1 for a line in no band.
    """

    low_hz: np.ndarray
    high_hz: np.ndarray
    index: np.ndarray

    @classmethod
    def on_lines(cls, f_hz: np.ndarray, f_low_hz: float, f_high_hz: float,
                 per_octave: int = BANDS_PER_OCTAVE) -> Bands:
        """The 1/``per_octave``-octave bands of the lines ``f_hz`` within [f_low, f_high] [Hz]."""
        f = np.asarray(f_hz, dtype=float)
        n = np.round(per_octave * np.log2(np.maximum(f, 1e-300) / 1000.0)).astype(int)  # nearest centre
        inside = (f >= f_low_hz) & (f <= f_high_hz)
        used = np.unique(n[inside])
        index = np.full(f.shape, -1)
        index[inside] = np.searchsorted(used, n[inside])
        centre = 1000.0 * 2.0 ** (used / per_octave)
        half = 2.0 ** (0.5 / per_octave)
        low = np.maximum(centre / half, f_low_hz)
        high = np.minimum(centre * half, f_high_hz)
        return cls(low_hz=low, high_hz=high, index=index)

    @property
    def n_bands(self) -> int:
        return self.low_hz.size

    def sums(self, power: np.ndarray) -> np.ndarray:
        """Sum of ``power`` (..., n_lines) over each band's lines -> (..., n_bands)."""
        p = np.moveaxis(np.asarray(power, dtype=float), -1, 0)
        sel = self.index >= 0
        out = np.zeros((self.n_bands,) + p.shape[1:])
        np.add.at(out, self.index[sel], p[sel])
        return np.moveaxis(out, 0, -1)

    def error_db(self, measured_power: np.ndarray, target_power: np.ndarray) -> np.ndarray:
        """Band errors ``10 log10(sum measured / sum target)`` (..., n_bands) [dB]; NaN where the target is 0."""
        m, t = self.sums(measured_power), self.sums(target_power)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(t > 0, 10.0 * np.log10(m / np.where(t > 0, t, 1.0)), np.nan)

    def label(self, b: int) -> str:
        """``"25.2-28.3 Hz"``: the edges of band b."""
        return f"{self.low_hz[b]:.3g}-{self.high_hz[b]:.3g} Hz"
