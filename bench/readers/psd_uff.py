"""Six-direction casing-acceleration PSD as UFF dataset 58 (function type 9, power spectral density), via pyuff.

One dataset per direction: the response direction code ``rsp_dir`` 1..6 (+X +Y +Z +RX +RY +RZ, the sign
ignored) names a_x, a_y, a_z, alpha_Rx, alpha_Ry, alpha_Rz (:data:`meter.modal.CASING_AXES`); ordinate the
one-sided PSD [(m/s^2)^2/Hz, (rad/s^2)^2/Hz], abscissa the frequency [Hz]. All datasets share one
frequency grid; a direction without a dataset is zero (returned in ``missing``). Directions are taken as
independent, as for the CSV form (:mod:`bench.readers.psd_files`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.readers.psd_files import Psd6, PsdFileError
from meter.modal import CASING_AXES

_PSD = 9


def read_psd_uff(path: str | Path) -> tuple[Psd6, tuple[str, ...]]:
    """The PSD of the file and the directions it does not give (zero)."""
    import pyuff

    p = Path(path)
    try:
        uff = pyuff.UFF(str(p))
        types = list(uff.get_set_types())
    except Exception as exc:  # pyuff raises plain exceptions on a malformed file
        raise PsdFileError(f"{p}: not a readable UFF file ({exc})") from None
    f = None
    phi = {}
    for i, t in enumerate(types):
        if int(t) != 58:
            continue
        d = uff.read_sets(i)
        name = str(d.get("id1", "")).strip() or f"dataset {i}"
        if int(d.get("func_type", 0)) != _PSD:
            raise PsdFileError(f"{p}: {name}: function type {d.get('func_type')} is not a PSD (9)")
        k = abs(int(d.get("rsp_dir", 0)))
        if not 1 <= k <= 6:
            raise PsdFileError(f"{p}: {name}: response direction {d.get('rsp_dir')} is not one of 1..6 (+X..+RZ)")
        x = np.asarray(d["x"], dtype=float)
        y = np.asarray(d["data"])
        if np.iscomplexobj(y):
            if np.any(np.abs(y.imag) > 1e-12 * np.abs(y).max()):
                raise PsdFileError(f"{p}: {name}: an auto-spectrum must be real")
            y = y.real
        y = y.astype(float)
        if f is None:
            f = x
        elif x.shape != f.shape or not np.allclose(x, f, rtol=1e-9):
            raise PsdFileError(f"{p}: {name}: frequency grid differs from the first dataset's")
        axis = CASING_AXES[k - 1]
        if axis in phi:
            raise PsdFileError(f"{p}: {name}: direction {axis} given twice")
        if not np.all(np.isfinite(y)) or np.any(y < 0):
            raise PsdFileError(f"{p}: {name}: PSD values must be finite and non-negative")
        phi[axis] = y
    if f is None:
        raise PsdFileError(f"{p}: no dataset 58 in the file")
    if f.size < 2 or np.any(np.diff(f) <= 0) or f[0] < 0:
        raise PsdFileError(f"{p}: frequencies must be non-negative and strictly increasing")
    missing = tuple(a for a in CASING_AXES if a not in phi)
    return Psd6(f_hz=f, phi=np.vstack([phi.get(a, np.zeros(f.size)) for a in CASING_AXES])), missing
