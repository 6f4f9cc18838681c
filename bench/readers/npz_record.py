"""NPZ time recordings (``numpy.savez`` / ``savez_compressed``), streamed from the archive.

Members: ``data`` (n_samples, n_channels) float array (C order: one row per sample, so a chunk of rows is
a contiguous run of bytes), ``fs_hz`` (scalar, optional), ``channels`` (str array, optional: default
``ch0``, ``ch1``, ...) and ``units`` (str array, optional). ``np.load`` would inflate ``data`` whole; here
the member is opened through :mod:`zipfile` and read sequentially after its ``.npy`` header, chunk by
chunk, so memory is one chunk even for a compressed archive.
"""

from __future__ import annotations

import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.readers.record_base import Record, RecordError


class NpzRecord(Record):
    format = "npz"

    def __init__(self, path: Path) -> None:
        try:
            self._zip = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError) as exc:
            raise RecordError(f"{path}: not a readable NPZ archive ({exc})") from None
        members = set(self._zip.namelist())
        if "data.npy" not in members:
            self._zip.close()
            raise RecordError(f"{path}: no 'data' array (expected data (n_samples, n_channels), fs_hz, channels, units)")
        shape, dtype, fortran = self._header()
        if len(shape) != 2 or fortran or dtype.kind not in "fiu":
            self._zip.close()
            raise RecordError(f"{path}: 'data' must be a C-order real array (n_samples, n_channels), got shape "
                              f"{shape}, dtype {dtype}{', Fortran order' if fortran else ''}")
        self._dtype = dtype
        small = {k[:-4]: self._small(k) for k in ("fs_hz.npy", "channels.npy", "units.npy") if k in members}
        n_ch = shape[1]
        channels = [str(c) for c in np.atleast_1d(small["channels"])] if "channels" in small else [
            f"ch{i}" for i in range(n_ch)]
        units = [str(u) for u in np.atleast_1d(small["units"])] if "units" in small else [None] * n_ch
        for label, v in (("channels", channels), ("units", units)):
            if len(v) != n_ch:
                self._zip.close()
                raise RecordError(f"{path}: '{label}' has {len(v)} entries for {n_ch} channels")
        fs = float(np.asarray(small["fs_hz"]).ravel()[0]) if "fs_hz" in small else None
        super().__init__(path, channels, units, fs, shape[0])

    def _header(self):
        with self._zip.open("data.npy") as fh:
            return _read_header(fh)

    def _small(self, member: str):
        with self._zip.open(member) as fh:
            return np.lib.format.read_array(fh, allow_pickle=False)

    def chunks(self, size: int) -> Iterator[np.ndarray]:
        n_ch = len(self.channels)
        row = self._dtype.itemsize * n_ch
        with self._zip.open("data.npy") as fh:
            _read_header(fh)
            left = self.n_samples
            while left > 0:
                k = min(size, left)
                buf = fh.read(k * row)
                if len(buf) != k * row:
                    raise RecordError(f"{self.path}: 'data' ends early ({self.n_samples - left + len(buf) // row} "
                                      f"of {self.n_samples} samples)")
                yield np.frombuffer(buf, dtype=self._dtype).reshape(k, n_ch).T.astype(float)
                left -= k

    def close(self) -> None:
        self._zip.close()


def _read_header(fh) -> tuple[tuple[int, ...], np.dtype, bool]:
    """Shape, dtype and Fortran flag of a ``.npy`` stream, leaving ``fh`` at the first data byte."""
    major, _ = np.lib.format.read_magic(fh)
    read = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
    shape, fortran, dtype = read(fh)
    return shape, dtype, fortran
