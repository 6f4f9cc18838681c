"""TDMS recordings (LabVIEW, NI DAQ) through npTDMS, in streaming mode.

``TdmsFile.open`` reads only the metadata; each chunk is read per channel with
``TdmsChannel.read_data(offset, length)``, so memory is one chunk whatever the file size. Channels are named
``group/channel``, or ``channel`` alone when that is unique in the file. The sample rate is
1 / ``wf_increment`` (NI's waveform property), the unit ``unit_string``; every channel must have the same
length and rate.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.readers.record_base import Record, RecordError


class TdmsRecord(Record):
    format = "tdms"

    def __init__(self, path: Path) -> None:
        from nptdms import TdmsFile

        try:
            self._file = TdmsFile.open(str(path))
        except Exception as exc:  # npTDMS raises plain exceptions on a malformed file
            raise RecordError(f"{path}: not a readable TDMS file ({exc})") from None
        chans = [c for g in self._file.groups() for c in g.channels()]
        if not chans:
            self._file.close()
            raise RecordError(f"{path}: the TDMS file holds no channels")
        short = [c.name for c in chans]
        names = [c.name if short.count(c.name) == 1 else f"{c.group_name}/{c.name}" for c in chans]
        lengths = {len(c) for c in chans}
        if len(lengths) != 1:
            bad = next(n for n, c in zip(names, chans, strict=True) if len(c) != len(chans[0]))
            self._file.close()
            raise RecordError(f"{path}: channel {bad!r}: length differs from channel {names[0]!r} "
                              f"({sorted(lengths)} samples)")
        rates = []
        for c in chans:
            inc = c.properties.get("wf_increment")
            rates.append(None if inc is None else 1.0 / float(inc) if float(inc) > 0 else float("nan"))
        known = [r for r in rates if r is not None]
        if known and (len(known) != len(rates) or not np.allclose(known, known[0], rtol=1e-9)):
            bad = names[next(i for i, r in enumerate(rates) if r is None or not np.isclose(r, known[0]))]
            self._file.close()
            raise RecordError(f"{path}: channel {bad!r}: its sample rate (wf_increment) differs from the others")
        self._chans = chans
        super().__init__(path, names, [c.properties.get("unit_string") for c in chans],
                         known[0] if known else None, lengths.pop())

    def chunks(self, size: int) -> Iterator[np.ndarray]:
        for start in range(0, self.n_samples, size):
            k = min(size, self.n_samples - start)
            yield np.vstack([np.asarray(c.read_data(start, k), dtype=float) for c in self._chans])

    def close(self) -> None:
        self._file.close()
