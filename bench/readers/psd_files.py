"""CSV files of a six-direction casing-acceleration PSD (the input of ``bench model error --psd FILE``).

Format (comma-separated, one header line, ``#`` lines are comments)::

    # one-sided PSD; f_hz [Hz], a_* [(m/s^2)^2/Hz], alpha_* [(rad/s^2)^2/Hz]
    f_hz,a_x,a_y,a_z,alpha_Rx,alpha_Ry,alpha_Rz
    1.0,1e-8,1e-8,1e-8,0,0,0
    ...

The header must name exactly these seven columns (any order). Frequencies must be strictly increasing and
non-negative; PSD values finite and non-negative. Each directional column is a one-sided auto-spectrum;
the directions are taken as independent.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.errors import BadInput
from meter.modal import CASING_AXES

#: Column names of the file, frequency first.
COLUMNS: tuple[str, ...] = ("f_hz", *CASING_AXES)

#: Units line written as the file's first comment.
UNITS_COMMENT = "one-sided PSD; f_hz [Hz], a_x a_y a_z [(m/s^2)^2/Hz], alpha_Rx alpha_Ry alpha_Rz [(rad/s^2)^2/Hz]"


class PsdFileError(BadInput, ValueError):
    """A malformed PSD file; the message names the file, line and column."""


@dataclass(frozen=True)
class Psd6:
    """A six-direction one-sided PSD.

    Attributes
    ----------
    f_hz : (nf,) array
        Frequencies [Hz], strictly increasing.
    phi : (6, nf) array
        PSD per direction in :data:`meter.modal.CASING_AXES` order [(m/s^2)^2/Hz, (rad/s^2)^2/Hz].
    comments : tuple of str
        Comment lines of the file (without ``#``).
    """

    f_hz: np.ndarray
    phi: np.ndarray
    comments: tuple[str, ...] = ()


def read_psd_csv(path: str | Path) -> Psd6:
    """Read a PSD file; :class:`PsdFileError` names the offending line and column."""
    p = Path(path)
    if not p.is_file():
        raise PsdFileError(f"PSD file {str(p)!r} does not exist")
    comments: list[str] = []
    header: list[str] | None = None
    data: list[list[float]] = []
    for lineno, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            comments.append(text[1:].strip())
            continue
        fields = next(csv.reader([text]))
        if header is None:
            header = [x.strip() for x in fields]
            _check_header(p, lineno, header)
            i_f = header.index("f_hz")
            continue
        if len(fields) != len(header):
            raise PsdFileError(f"{p}:{lineno}: expected {len(header)} fields, got {len(fields)}")
        row = [_number(p, lineno, name, field) for name, field in zip(header, fields, strict=True)]
        if data and row[i_f] <= data[-1][i_f]:
            raise PsdFileError(
                f"{p}:{lineno}: column 'f_hz': {row[i_f]} does not increase (previous {data[-1][i_f]})"
            )
        data.append(row)
    if header is None:
        raise PsdFileError(f"{p}: no header line (expected {','.join(COLUMNS)})")
    if len(data) < 2:
        raise PsdFileError(f"{p}: needs at least two data rows, got {len(data)}")
    arr = np.array(data)
    phi = np.vstack([arr[:, header.index(a)] for a in CASING_AXES])
    return Psd6(f_hz=arr[:, i_f], phi=phi, comments=tuple(comments))


def _number(p: Path, lineno: int, name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise PsdFileError(f"{p}:{lineno}: column {name!r}: {text.strip()!r} is not a number") from None
    if not np.isfinite(value):
        raise PsdFileError(f"{p}:{lineno}: column {name!r}: {text.strip()!r} is not finite")
    if value < 0:
        raise PsdFileError(f"{p}:{lineno}: column {name!r}: {value} is negative")
    return value


def _check_header(p: Path, lineno: int, header: list[str]) -> None:
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise PsdFileError(f"{p}:{lineno}: header is missing column(s) {missing} (expected {','.join(COLUMNS)})")
    unknown = [c for c in header if c not in COLUMNS]
    if unknown:
        raise PsdFileError(f"{p}:{lineno}: header has unknown column(s) {unknown} (expected {','.join(COLUMNS)})")
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise PsdFileError(f"{p}:{lineno}: header repeats column(s) {dup}")


def write_psd_csv(path: str | Path, f_hz, phi, comments: tuple[str, ...] | list[str] = ()) -> None:
    """Write a PSD file (values with 17 significant digits, so a read gives the same numbers back)."""
    f = np.asarray(f_hz, dtype=float)
    ph = np.asarray(phi, dtype=float)
    if f.ndim != 1 or ph.shape != (6, f.size):
        raise ValueError(f"need f_hz (nf,) and phi (6, nf); got {f.shape} and {ph.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(ph))):
        raise ValueError("f_hz and phi must be finite")
    if np.any(f < 0) or np.any(np.diff(f) <= 0):
        raise ValueError("f_hz must be non-negative and strictly increasing")
    if np.any(ph < 0):
        raise ValueError("phi must be non-negative")
    if any("\n" in c or "\r" in c for c in comments):
        raise ValueError("comments must be single lines")
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        fh.write(f"# {UNITS_COMMENT}\n")
        for c in comments:
            if c != UNITS_COMMENT:
                fh.write(f"# {c}\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for k in range(f.size):
            w.writerow([repr(float(f[k]))] + [repr(float(x)) for x in ph[:, k]])
