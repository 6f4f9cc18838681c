"""The common face of every recording reader: :class:`Record` (channels, units, rate, chunks) and its error."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.errors import BadInput


class RecordError(BadInput, ValueError):
    """A recording that cannot be used; the message names the file (and channel) and what is wrong."""


class Record(ABC):
    """A multichannel time recording read in chunks.

    Attributes
    ----------
    path : Path
    format : str
    channels : tuple of str
    units : tuple of (str or None)
    fs_hz : float or None
        Sample rate the file states [Hz].
    n_samples : int
        Samples per channel.
    """

    format = ""

    def __init__(self, path: Path, channels, units, fs_hz: float | None, n_samples: int) -> None:
        self.path = Path(path)
        self.channels = tuple(str(c) for c in channels)
        self.units = tuple(None if u in (None, "") else str(u) for u in units)
        self.fs_hz = None if fs_hz is None else float(fs_hz)
        self.n_samples = int(n_samples)
        if len(self.units) != len(self.channels):
            raise RecordError(f"{self.path}: {len(self.channels)} channels but {len(self.units)} units")
        if len(set(self.channels)) != len(self.channels):
            dup = sorted({c for c in self.channels if self.channels.count(c) > 1})
            raise RecordError(f"{self.path}: channel name(s) {dup} repeat")
        if not self.channels:
            raise RecordError(f"{self.path}: no channels")

    @abstractmethod
    def chunks(self, size: int) -> Iterator[np.ndarray]:
        """Yield (n_channels, k) float64 blocks, k <= ``size``, in time order, covering the record."""

    @abstractmethod
    def close(self) -> None:
        """Release the file."""

    def __enter__(self) -> Record:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def uniform_rate(path: Path, channel: str, t: np.ndarray) -> float:
    """Sample rate [Hz] of a time axis ``t`` [s]; RecordError if it is not uniform to 1e-6."""
    if t.size < 2:
        raise RecordError(f"{path}: channel {channel!r}: fewer than two samples, no sample rate")
    dt = np.diff(t)
    step = (t[-1] - t[0]) / (t.size - 1)
    if not (np.isfinite(step) and step > 0) or np.max(np.abs(dt - step)) > 1e-6 * step:
        raise RecordError(f"{path}: channel {channel!r}: the time axis is not uniform (no single sample rate)")
    return 1.0 / step
