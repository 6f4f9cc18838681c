"""CSV time recordings: one header line of channel names, one row per sample.

Format (comma-separated; ``#`` lines before the header are metadata or comments)::

    # sample_rate_hz: 24000
    # units: V, V, V
    ai0,ai1,ai2
    0.0123,-0.0040,0.0007
    ...

The sample rate comes from the ``sample_rate_hz`` comment or, when the first column is named ``time_s``,
from its (uniform) spacing; the units comment lists one unit per channel (``time_s`` excluded). The file is
read twice, both times line by line: once to count the rows and read the time span, then in chunks.
"""

from __future__ import annotations

import csv
import io
import itertools
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.readers.record_base import Record, RecordError

TIME_COLUMN = "time_s"
#: A time stamp may deviate from the uniform grid by this fraction of a sample step (text rounding).
TIME_TOLERANCE_STEPS = 0.01


class CsvRecord(Record):
    format = "csv"

    def __init__(self, path: Path) -> None:
        meta: dict[str, str] = {}
        header: list[str] | None = None
        n = 0
        t_first = t_last = None
        with path.open(encoding="utf-8", newline="") as fh:
            for lineno, line in enumerate(fh, start=1):
                text = line.strip()
                if not text:
                    continue
                if header is None:
                    if text.startswith("#"):
                        key, sep, value = text[1:].partition(":")
                        if sep:
                            meta[key.strip().lower()] = value.strip()
                        continue
                    header = [h.strip() for h in next(csv.reader([text]))]
                    self._header_line = lineno
                    continue
                if text.startswith("#"):
                    continue
                if header[0] == TIME_COLUMN:
                    t = _float(path, lineno, TIME_COLUMN, text.split(",", 1)[0])
                    t_first = t if t_first is None else t_first
                    t_last = t
                n += 1
        if header is None:
            raise RecordError(f"{path}: no header line of channel names")
        self._time = header[0] == TIME_COLUMN
        names = header[1:] if self._time else header
        fs = None
        if "sample_rate_hz" in meta:
            fs = _float(path, 0, "sample_rate_hz comment", meta["sample_rate_hz"])
        if self._time:
            if n < 2:
                raise RecordError(f"{path}: column {TIME_COLUMN!r}: fewer than two samples, no sample rate")
            fs_t = (n - 1) / (t_last - t_first) if t_last > t_first else float("nan")
            if not np.isfinite(fs_t):
                raise RecordError(f"{path}: column {TIME_COLUMN!r}: time does not increase")
            if fs is not None and not np.isclose(fs, fs_t, rtol=1e-4):
                raise RecordError(f"{path}: the sample_rate_hz comment says {fs:g} Hz, column {TIME_COLUMN!r} "
                                  f"gives {fs_t:g} Hz")
            fs, self._t0 = fs_t, t_first
        units: list[str | None] = [None] * len(names)
        if "units" in meta:
            units = [u.strip() for u in meta["units"].split(",")]
            if len(units) != len(names):
                raise RecordError(f"{path}: the units comment lists {len(units)} units for {len(names)} channels")
        super().__init__(path, names, units, fs, n)

    def chunks(self, size: int) -> Iterator[np.ndarray]:
        width = len(self.channels) + (1 if self._time else 0)
        index = 0
        with self.path.open(encoding="utf-8", newline="") as fh:
            rows = ((k, line) for k, line in enumerate(fh, start=1)
                    if k > self._header_line and line.strip() and not line.lstrip().startswith("#"))
            while True:
                batch = list(itertools.islice(rows, size))
                if not batch:
                    return
                try:
                    a = np.loadtxt(io.StringIO("".join(line for _, line in batch)), delimiter=",", ndmin=2)
                except ValueError:
                    lineno, name, bad = _find_bad(batch, self.channels, self._time)
                    raise RecordError(f"{self.path}:{lineno}: channel {name!r}: {bad!r} is not a number") from None
                if a.shape[1] != width:
                    raise RecordError(f"{self.path}:{batch[0][0]}: expected {width} fields per row, got {a.shape[1]}")
                if self._time:
                    expect = self._t0 + (index + np.arange(a.shape[0])) / self.fs_hz
                    off = np.abs(a[:, 0] - expect) * self.fs_hz
                    if np.any(off > TIME_TOLERANCE_STEPS):
                        k = int(np.argmax(off > TIME_TOLERANCE_STEPS))
                        raise RecordError(f"{self.path}:{batch[k][0]}: column {TIME_COLUMN!r}: the time axis is not "
                                          "uniform (a missing or repeated sample?)")
                    a = a[:, 1:]
                index += a.shape[0]
                yield a.T

    def close(self) -> None:
        """Nothing to release: :meth:`chunks` opens and closes the file itself."""


def _float(path: Path, lineno: int, name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise RecordError(f"{path}:{lineno}: {name}: {text.strip()!r} is not a number") from None


def _find_bad(batch, channels, has_time) -> tuple[int, str, str]:
    names = ([TIME_COLUMN] if has_time else []) + list(channels)
    for lineno, line in batch:
        for name, field in zip(names, line.strip().split(","), strict=False):
            try:
                float(field)
            except ValueError:
                return lineno, name, field.strip()
    return batch[0][0], "?", "?"
