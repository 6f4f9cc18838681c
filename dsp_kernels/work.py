"""Work arrays that a block processor keeps from block to block.

On this bench's hosts a fresh array of a few MB costs more in page faults than the product written into
it (copying 1.1 MB in six fresh chunks: 605 µs with glibc's default malloc, 42 µs into kept memory), so the
signal path's temporaries (the meter's casing inputs and phasor, the platform's modal inputs) live here.
"""

from __future__ import annotations

import numpy as np


class WorkArrays:
    """Named float64 work arrays, each the front of a buffer grown to the largest shape asked for.

    Memory stays bounded by the largest block seen, however long a run is; blocks of varying size (the
    controller's blocks cut at its unlocks) reuse the same buffer. The arrays are overwritten by the next
    request of the same name: they never leave their processor.
    """

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}

    def get(self, name: str, rows: int, columns: int) -> np.ndarray:
        """A C-contiguous (rows, columns) float64 array, contents undefined."""
        buf = self._buffers.get(name)
        if buf is None or buf.size < rows * columns:
            buf = self._buffers[name] = np.empty(rows * columns)
        return buf[:rows * columns].reshape(rows, columns)
