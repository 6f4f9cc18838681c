"""Site recordings + channel map -> checked blocks of the six casing accelerations at the meter origin.

:class:`CasingStream` opens each recording, checks it against the map before reading any sample (sample
rate stated and consistent, mapped channels present, units matching, record long enough), then yields
a0 (6, k) blocks: the mapped channels converted to m/s^2 (sensitivity and offset) and combined rigidly
(Eq. 30, :mod:`estimator.rigid_body`). While reading, every block is checked for NaN/Inf and clipping
(:class:`ClipDetector`); the first fault raises :class:`~bench.readers.records.RecordError` naming the
file, the channel and the sample.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.readers.channel_map import ChannelMap
from bench.readers.params import ClipParams
from bench.readers.records import Record, RecordError, open_record

#: Samples per channel read at a time (memory: a few MB per channel whatever the file size).
CHUNK_SAMPLES = 1 << 16


class ClipDetector:
    """Streaming flat-top detector for one channel (block-size invariant: runs span block boundaries).

    Parameters
    ----------
    params : ClipParams
    full_scale : float or None
        Known full scale in the channel's unit, or None (then flat tops at the record's extreme count).
    """

    def __init__(self, params: ClipParams, full_scale: float | None) -> None:
        self.p = params
        self.level = None if full_scale is None else params.full_scale_fraction * full_scale
        self._last = np.nan      # last sample of the previous block
        self._run = 0            # length of the run of equal samples ending there
        self._extreme = -np.inf  # largest |x| so far
        self._runs_at_extreme = 0
        self._counted = False    # the current run was already counted
        self.first_clip: int | None = None  # sample index where a full-scale clip was found
        self._n = 0

    def process(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return
        if self.level is not None:
            self._full_scale(x)
        else:
            self._flat_tops(x)
        self._n += x.size

    def _full_scale(self, x: np.ndarray) -> None:
        hit = np.abs(x) >= self.level
        ext = np.concatenate([np.ones(min(self._run, self.p.run_samples), dtype=bool), hit])
        carry = ext.size - x.size
        if self.first_clip is None and ext.size >= self.p.run_samples:
            win = np.lib.stride_tricks.sliding_window_view(ext, self.p.run_samples).all(axis=1)
            if win.any():
                self.first_clip = self._n - carry + int(np.argmax(win))
        tail = int(np.argmax(~hit[::-1])) if not hit.all() else hit.size + self._run
        self._run = tail

    def _flat_tops(self, x: np.ndarray) -> None:
        # runs of equal samples; the first may continue the previous block's last run
        new = x != np.concatenate([[self._last], x[:-1]])
        starts = np.flatnonzero(new)
        continued = starts.size == 0 or starts[0] != 0
        if continued:
            starts = np.concatenate([[0], starts])
        lengths = np.diff(np.concatenate([starts, [x.size]]))
        if continued:
            lengths[0] += self._run
        values = np.abs(x[starts])
        top = max(self._extreme, float(values.max()))
        if top > self._extreme:  # a new extreme: flat tops at the old one were not at the rail
            self._extreme, self._runs_at_extreme = top, 0
            if continued:
                self._counted = False
        flat = (values == top) & (lengths >= self.p.run_samples)
        n_flat = int(flat.sum())
        if continued and flat[0] and self._counted:
            n_flat -= 1  # already counted in the previous block
        self._runs_at_extreme += n_flat
        self._last = x[-1]
        self._run = int(lengths[-1])
        self._counted = bool(flat[-1])

    @property
    def clipped(self) -> bool:
        if self.level is not None:
            return self.first_clip is not None
        return self._runs_at_extreme >= self.p.min_runs


@dataclass(frozen=True)
class StreamInfo:
    """What was opened: per record its path, format, sample rate and samples; notes for the report."""

    records: tuple[tuple[Path, str, float, int], ...]
    fs_hz: float
    notes: tuple[str, ...]

    @property
    def duration_s(self) -> float:
        return sum(n for *_, n in self.records) / self.fs_hz


class CasingStream:
    """Checked a0 blocks from site recordings (module docstring).

    Parameters
    ----------
    paths : sequence of Path
        Recordings of the same channels at the same rate, consecutive in time (a logger's hourly files);
        each is analysed as its own record (no Welch segment spans two files).
    channel_map : ChannelMap
    clip : ClipParams
    min_record_s : callable
        fs [Hz] -> shortest usable record [s] (``SiteParams.min_record_s``).
    f_max_hz : float
        Highest frequency analysed: the rate's Nyquist frequency must lie above it.
    """

    def __init__(self, paths: Sequence[Path], channel_map: ChannelMap, clip: ClipParams, min_record_s,
                 f_max_hz: float) -> None:
        if not paths:
            raise RecordError("no recording given")
        self.map = channel_map
        self.clip = clip
        notes: list[str] = []
        recs = []
        fs_all = None
        for path in paths:
            with open_record(path) as rec:
                fs = self._rate(rec)
                idx = self._indices(rec)
                notes += channel_map.check_units(rec.path, [rec.units[i] for i in idx])
                if rec.n_samples / fs < min_record_s(fs):
                    raise RecordError(
                        f"{rec.path}: record too short: {rec.n_samples / fs:.3g} s, the lowest frequency asked for "
                        f"needs at least {min_record_s(fs):.3g} s")
                if fs / 2 <= f_max_hz:
                    raise RecordError(f"{rec.path}: wrong sample rate: {fs:g} Hz puts Nyquist at or below the "
                                      f"highest frequency analysed ({f_max_hz:g} Hz)")
                if fs_all is not None and not np.isclose(fs, fs_all, rtol=1e-9):
                    raise RecordError(f"{rec.path}: sample rate {fs:g} Hz differs from the first record's {fs_all:g} Hz")
                fs_all = fs
                recs.append((rec.path, rec.format, fs, rec.n_samples))
        for a in channel_map.combination.assumptions:
            notes.append(f"assumption: {a.describe()}")
        self.info = StreamInfo(records=tuple(recs), fs_hz=float(fs_all), notes=tuple(notes))

    def _rate(self, rec: Record) -> float:
        fs, want = rec.fs_hz, self.map.sample_rate_hz
        if fs is None and want is None:
            raise RecordError(f"{rec.path}: missing sample rate: the file states none; give sample_rate_hz in "
                              f"{self.map.path}")
        if fs is not None and not (np.isfinite(fs) and fs > 0):
            raise RecordError(f"{rec.path}: wrong sample rate: the file states {fs!r} Hz")
        if fs is not None and want is not None and not np.isclose(fs, want, rtol=1e-6):
            raise RecordError(f"{rec.path}: wrong sample rate: the file states {fs:g} Hz, the map "
                              f"{self.map.path.name} says {want:g} Hz")
        return float(fs if fs is not None else want)

    def _indices(self, rec: Record) -> list[int]:
        missing = [n for n in self.map.names if n not in rec.channels]
        if missing:
            raise RecordError(f"{rec.path}: channel(s) {missing} of the map {self.map.path.name} are missing from "
                              f"the file (it has: {', '.join(rec.channels)})")
        return [rec.channels.index(n) for n in self.map.names]

    def records(self) -> Iterator[Iterator[np.ndarray]]:
        """One iterator of a0 (6, k) blocks [m/s^2, rad/s^2] per recording, in order."""
        for path, *_ in self.info.records:
            yield self._blocks(path)

    def _blocks(self, path: Path) -> Iterator[np.ndarray]:
        with open_record(path) as rec:
            idx = self._indices(rec)
            units = [rec.units[i] for i in idx]
            scale, offset = self.map.scale_offset(units)
            detectors = [ClipDetector(self.clip, 1.0 if u == "FS" else c.full_scale_v)
                         for c, u in zip(self.map.channels, units, strict=True)]
            start = 0
            for chunk in rec.chunks(CHUNK_SAMPLES):
                x = chunk[idx]
                bad = ~np.isfinite(x)
                if bad.any():
                    ch, k = np.argwhere(bad)[0]
                    raise RecordError(f"{path}: channel {self.map.names[ch]!r}: sample {start + k} is "
                                      f"{x[ch, k]} (NaN or Inf)")
                for ch, det in enumerate(detectors):
                    det.process(x[ch])
                    if det.level is not None and det.clipped:
                        raise RecordError(f"{path}: channel {self.map.names[ch]!r}: clipped at sample "
                                          f"{det.first_clip} (flat top at the full scale)")
                start += x.shape[1]
                yield self.map.combination.process(x * scale[:, None] - offset[:, None])
            for ch, det in enumerate(detectors):
                if det.clipped:
                    raise RecordError(f"{path}: channel {self.map.names[ch]!r}: clipped ({det._runs_at_extreme} "
                                      f"flat tops at its extreme value {det._extreme:g})")
