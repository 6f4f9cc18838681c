"""Block-streaming polyphase resampling, sample for sample equal to ``scipy.signal.resample_poly``.

``resample_poly(x, up, down)`` on a whole record needs the record in memory. :class:`StreamingResampler`
gives the same output (to rounding) from blocks of any size: it uses the same FIR filter and padding as
scipy (Kaiser window, beta 5, half-length 10 max(up, down), scaled by ``up``, zero pre-padding so the output
is centred) and applies ``scipy.signal.upfirdn`` to a buffer that starts at a multiple of ``down``, so
each buffer's output grid coincides with the whole record's. Only the input samples still needed by a
future output (about ``2 * 10 max(up, down) / up`` of them) are kept between blocks; :meth:`flush` ends
the record with the zeros scipy assumes beyond it.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from scipy import signal


def rational_ratio(fs_in_hz: float, fs_out_hz: float, max_denominator: int = 10000) -> tuple[int, int]:
    """(up, down), coprime, with fs_in up / down = fs_out exactly; ValueError if no such small pair."""
    r = Fraction(fs_out_hz / fs_in_hz).limit_denominator(max_denominator)
    if r <= 0 or abs(float(r) * fs_in_hz - fs_out_hz) > 1e-9 * fs_out_hz:
        raise ValueError(f"no rational resampling ratio (denominator <= {max_denominator}) from {fs_in_hz} Hz "
                         f"to {fs_out_hz} Hz")
    return r.numerator, r.denominator


def resample_filter(up: int, down: int) -> np.ndarray:
    """The FIR filter ``resample_poly(..., window=("kaiser", 5.0))`` designs (before its ``up`` scaling)."""
    max_rate = max(up, down)
    half_len = 10 * max_rate
    return signal.firwin(2 * half_len + 1, 1.0 / max_rate, window=("kaiser", 5.0))


class StreamingResampler:
    """Resample rows of blocks by up/down, equal to ``resample_poly(x, up, down, axis=-1)`` on the whole.

    Parameters
    ----------
    up, down : int
        Coprime positive integers.
    n_channels : int
        Rows of each block.
    """

    def __init__(self, up: int, down: int, n_channels: int) -> None:
        if not (up >= 1 and down >= 1 and np.gcd(up, down) == 1):
            raise ValueError(f"up and down must be coprime positive integers, got {up}, {down}")
        self.up, self.down = int(up), int(down)
        self._identity = self.up == self.down == 1  # resample_poly returns a copy then
        h = resample_filter(up, down) if not self._identity else np.ones(1)
        half_len = (h.size - 1) // 2
        pre = down - half_len % down
        self._remove = (half_len + pre) // down  # r: outputs scipy drops at the start
        self._h = np.concatenate([np.zeros(pre), h * up])
        self._buf = np.zeros((n_channels, 0))
        self._a = 0        # global index of the buffer's first input sample (a multiple of down)
        self._n_in = 0     # input samples received
        self._m = 0        # next output index
        self._done = False

    def _emit(self, m_stop: int) -> np.ndarray:
        """Outputs m_next .. m_stop - 1 from the buffer, then drop the inputs no longer needed."""
        if m_stop <= self._m or self._buf.shape[1] == 0:
            return np.zeros((self._buf.shape[0], 0))
        z = signal.upfirdn(self._h, self._buf, self.up, self.down, axis=-1)
        j0 = self._m + self._remove - self._a * self.up // self.down
        out = z[:, j0:j0 + (m_stop - self._m)]
        self._m = m_stop
        # first input still needed by output m: n > ((m + r) down - len(h)) / up
        n_min = ((self._m + self._remove) * self.down - self._h.size) // self.up + 1
        a_new = max(self._a, (max(n_min, 0) // self.down) * self.down)
        self._buf = self._buf[:, a_new - self._a:]
        self._a = a_new
        return out

    def process(self, block) -> np.ndarray:
        """Resample the next input samples (n_channels, n); returns the outputs now complete."""
        if self._done:
            raise ValueError("the resampler was flushed; start a new one")
        x = np.asarray(block, dtype=float)
        if x.ndim != 2 or x.shape[0] != self._buf.shape[0]:
            raise ValueError(f"block must have shape ({self._buf.shape[0]}, n), got {x.shape}")
        if self._identity:
            self._n_in += x.shape[1]
            return x.copy()
        self._buf = np.concatenate([self._buf, x], axis=1)
        self._n_in += x.shape[1]
        # output m needs inputs up to n <= (m + r) down / up
        m_stop = ((self._n_in - 1) * self.up) // self.down - self._remove + 1 if self._n_in else 0
        return self._emit(max(m_stop, self._m))

    def flush(self) -> np.ndarray:
        """The remaining outputs, up to scipy's length ceil(n_in up / down), with zeros past the end."""
        if self._identity:
            self._done = True
            return np.zeros((self._buf.shape[0], 0))
        n_out = -(-self._n_in * self.up // self.down)
        last_input = ((n_out - 1 + self._remove) * self.down) // self.up + 1
        pad = max(last_input - self._n_in, 0)
        self._buf = np.concatenate([self._buf, np.zeros((self._buf.shape[0], pad))], axis=1)
        self._done = True
        return self._emit(n_out)
