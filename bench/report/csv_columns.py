"""Writing a figure's data as CSV columns (shared by the figure modules, which do not import each other)."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path

import numpy as np


def write_csv(path: Path, header: Iterable[str], columns: Iterable[np.ndarray]) -> Path:
    """Write equal-length columns to ``path`` with a header row."""
    cols = [np.asarray(c) for c in columns]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(header))
        for row in zip(*cols, strict=True):
            w.writerow([f"{v:.10g}" for v in row])
    return path
