"""UFF dataset 58 time records (function type 1, abscissa time) through pyuff.

pyuff reads a dataset whole, so the file is read one dataset (one channel) at a time and each channel
is copied into a float64 memory map in a temporary folder; :meth:`Uff58Record.chunks` then reads the maps
in chunks. Peak memory is one channel, not the file. Channel name: ``id1`` (or ``node<rsp_node>:<rsp_dir>``
when id1 is empty); unit: the ordinate's units label; sample rate: 1 / the abscissa increment (or the
uniform spacing of the abscissa values).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.readers.record_base import Record, RecordError, uniform_rate

_TIME_RESPONSE = 1
_TIME_ABSCISSA = 17


class Uff58Record(Record):
    format = "uff58"

    def __init__(self, path: Path) -> None:
        import pyuff

        try:
            uff = pyuff.UFF(str(path))
            types = list(uff.get_set_types())
        except Exception as exc:  # pyuff raises plain exceptions
            raise RecordError(f"{path}: not a readable UFF file ({exc})") from None
        idx = [i for i, t in enumerate(types) if int(t) == 58]
        if not idx:
            raise RecordError(f"{path}: no dataset 58 in the file")
        self._tmp = tempfile.TemporaryDirectory(prefix="bench-uff58-")
        names, units, rates, self._maps = [], [], [], []
        n = None
        for k, i in enumerate(idx):
            d = uff.read_sets(i)
            name = str(d.get("id1", "")).strip() or f"node{d.get('rsp_node')}:{d.get('rsp_dir')}"
            if int(d.get("func_type", 0)) != _TIME_RESPONSE or int(d.get("abscissa_spec_data_type", 0)) not in (
                    0, _TIME_ABSCISSA):
                self.close()
                raise RecordError(f"{path}: channel {name!r}: dataset 58 is not a time record "
                                  f"(func_type {d.get('func_type')}, abscissa type {d.get('abscissa_spec_data_type')})")
            data = np.asarray(d["data"])
            if np.iscomplexobj(data):
                self.close()
                raise RecordError(f"{path}: channel {name!r}: complex ordinate, not a time record")
            if n is not None and data.size != n:
                self.close()
                raise RecordError(f"{path}: channel {name!r}: {data.size} samples, the others {n}")
            n = data.size
            inc = float(d.get("abscissa_inc", 0.0) or 0.0)
            fs = 1.0 / inc if int(d.get("abscissa_spacing", 0)) == 1 and inc > 0 else uniform_rate(
                path, name, np.asarray(d["x"], dtype=float))
            if rates and not np.isclose(fs, rates[0], rtol=1e-6):
                self.close()
                raise RecordError(f"{path}: channel {name!r}: sample rate {fs:g} Hz, the others {rates[0]:g} Hz")
            rates.append(fs)
            names.append(name)
            label = str(d.get("ordinate_axis_units_lab", "")).strip()
            units.append(None if label.upper() in ("", "NONE") else label)
            m = np.lib.format.open_memmap(Path(self._tmp.name) / f"{k}.npy", mode="w+", dtype=float, shape=(n,))
            m[:] = data
            m.flush()
            self._maps.append(m)
            del d, data
        super().__init__(path, names, units, rates[0], n)

    def chunks(self, size: int) -> Iterator[np.ndarray]:
        for start in range(0, self.n_samples, size):
            yield np.vstack([np.array(m[start:start + size]) for m in self._maps])

    def close(self) -> None:
        self._maps = []
        self._tmp.cleanup()
