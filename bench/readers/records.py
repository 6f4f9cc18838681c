"""Time recordings of accelerometers, whatever the file format: channels, sample rate, units, read in chunks.

``open_record(path)`` picks the reader by the file's extension:

=============  =====================================  ==================================================
extension      format                                 sample rate / units from
=============  =====================================  ==================================================
.tdms          LabVIEW / NI DAQ (npTDMS)              ``wf_increment`` / ``unit_string`` properties
.uff .unv      UFF dataset 58, time records (pyuff)   abscissa increment / ordinate units label
.wav .flac     multichannel audio (soundfile)         the header / unit ``FS`` (fraction of full scale)
.csv           text, one column per channel           ``# sample_rate_hz: X`` / ``# units: V, V``, or a
                                                      ``time_s`` column / the units comment
.npz           numpy archive                          ``fs_hz``, ``channels``, ``units``, ``data``
=============  =====================================  ==================================================

Every reader gives the same thing, a :class:`Record`: ``channels``, ``units`` (None where the file names
none), ``fs_hz`` (None where the file gives none), ``n_samples`` and :meth:`Record.chunks`, which yields
(n_channels, k) float arrays of at most ``size`` samples, so memory stays bounded however long the file.
"""

from __future__ import annotations

from pathlib import Path

from bench.readers.record_base import Record, RecordError, uniform_rate

__all__ = ["FORMATS", "Record", "RecordError", "open_record", "uniform_rate"]

#: Extensions -> format name.
FORMATS: dict[str, str] = {
    ".tdms": "tdms", ".uff": "uff58", ".unv": "uff58", ".wav": "audio", ".flac": "audio", ".csv": "csv",
    ".npz": "npz",
}


def open_record(path: str | Path) -> Record:
    """Open ``path`` with the reader of its extension (:data:`FORMATS`)."""
    p = Path(path)
    if not p.is_file():
        raise RecordError(f"{p}: no such file")
    kind = FORMATS.get(p.suffix.lower())
    if kind is None:
        raise RecordError(f"{p}: unknown recording format {p.suffix!r} (known: {', '.join(sorted(FORMATS))})")
    if kind == "tdms":
        from bench.readers.tdms import TdmsRecord

        return TdmsRecord(p)
    if kind == "uff58":
        from bench.readers.uff58 import Uff58Record

        return Uff58Record(p)
    if kind == "audio":
        from bench.readers.audio import AudioRecord

        return AudioRecord(p)
    if kind == "csv":
        from bench.readers.csv_record import CsvRecord

        return CsvRecord(p)
    from bench.readers.npz_record import NpzRecord

    return NpzRecord(p)
