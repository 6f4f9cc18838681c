"""The broadband run's periodic FRF on the wire: one block (:mod:`bench.transport.codec`) on the
estimator's ``result`` queryable, asked for with ``{"run_id": ..., "part": "frf"}``.

Rows, each over the excited lines: ``f_hz`` (the line frequencies), ``re:<out>:<in>``, ``im:<out>:<in>`` of H, then ``noise:<out>:<in>`` (sigma_noise), ``total:<out>:<in>``
(sigma_total, NaN as a row flagged ``total_nan``), then ``condition``. The header holds ``u_rms``, the period and realisation counts and the input/output names. Float64 rows
round-trip bit-exactly.
"""

from __future__ import annotations

import numpy as np

from bench.transport.codec import decode_block, encode_block
from estimator.periodic_frf import PeriodicFrf


def _pairs(outputs: tuple[str, ...], inputs: tuple[str, ...]) -> list[tuple[int, int]]:
    return [(o, i) for o in range(len(outputs)) for i in range(len(inputs))]


def encode_frf(frf: PeriodicFrf, run_id: str, inputs: tuple[str, ...], outputs: tuple[str, ...]) -> bytes:
    """``frf`` (n_out x n_in lines) as one block."""
    pairs = _pairs(outputs, inputs)
    names = ["f_hz"]
    rows = [frf.f_hz]
    for part, arr in (("re", frf.H.real), ("im", frf.H.imag), ("noise", frf.sigma_noise)):
        for o, i in pairs:
            names.append(f"{part}:{outputs[o]}:{inputs[i]}")
            rows.append(arr[o, i])
    total_nan = bool(np.all(np.isnan(frf.sigma_total)))
    for o, i in pairs:
        names.append(f"total:{outputs[o]}:{inputs[i]}")
        rows.append(np.zeros(frf.f_hz.size) if total_nan else frf.sigma_total[o, i])
    names.append("condition")
    rows.append(frf.condition)
    df = float(frf.f_hz[1] - frf.f_hz[0]) if frf.f_hz.size > 1 else float(frf.f_hz[0])
    meta = {"run_id": run_id, "axis": "lines", "inputs": list(inputs),
            "outputs": list(outputs), "u_rms": [float(v) for v in frf.u_rms], "n_periods": frf.n_periods,
            "n_realisations": frf.n_realisations, "total_nan": total_nan}
    return encode_block(np.vstack(rows), seq=0, first_sample=0, fs_hz=1.0 / df, channels=names,
                        units=["-"] * len(names), meta=meta)


def decode_frf(payload: bytes) -> tuple[str, PeriodicFrf, tuple[str, ...], tuple[str, ...]]:
    """Inverse of :func:`encode_frf`: ``(run_id, frf, inputs, outputs)``."""
    block = decode_block(payload)
    m = block.meta
    inputs, outputs = tuple(m["inputs"]), tuple(m["outputs"])
    n_o, n_i, n_l = len(outputs), len(inputs), block.n_samples
    k = n_o * n_i
    if block.n_channels != 4 * k + 2:
        raise ValueError(f"FRF block has {block.n_channels} rows, expected {4 * k + 2}")
    f_hz, d = block.data[0].copy(), block.data[1:]
    shape = (n_o, n_i, n_l)
    total = np.full(shape, np.nan) if m["total_nan"] else d[3 * k:4 * k].reshape(shape)
    frf = PeriodicFrf(
        f_hz=f_hz,
        H=d[:k].reshape(shape) + 1j * d[k:2 * k].reshape(shape),
        sigma_noise=d[2 * k:3 * k].reshape(shape), sigma_total=total,
        u_rms=np.asarray(m["u_rms"], dtype=float), n_periods=int(m["n_periods"]),
        n_realisations=int(m["n_realisations"]), condition=d[4 * k].copy())
    return str(m["run_id"]), frf, inputs, outputs
