"""A Table 2 multi-sine run's line spectrum on the wire: one block (:mod:`bench.transport.codec`) on the
estimator's ``result`` queryable, asked for with ``{"run_id": ..., "part": "lines"}``.

Rows, each over the lines: ``f_hz``, then ``re:<ch>``, ``im:<ch>`` of the mean complex amplitude and
``var:<ch>`` of its variance (NaN with one period: flagged ``variance_nan``, sent as zeros). The header
holds the channel names and the period count. Float64 rows round-trip bit-exactly.
"""

from __future__ import annotations

import numpy as np

from bench.transport.codec import decode_block, encode_block
from estimator.line_spectrum import LineSpectrum


def encode_lines(lines: LineSpectrum, run_id: str, channels: tuple[str, ...]) -> bytes:
    """``lines`` (channels x lines) as one block."""
    c = lines.amplitude
    if c.shape[0] != len(channels):
        raise ValueError(f"line spectrum has {c.shape[0]} channels, names given for {len(channels)}")
    var_nan = bool(np.all(np.isnan(lines.variance)))
    names = ["f_hz"] + [f"{p}:{ch}" for p in ("re", "im", "var") for ch in channels]
    var = np.zeros(lines.variance.shape) if var_nan else lines.variance
    data = np.vstack([lines.f_hz[None], c.real, c.imag, var])
    df = float(lines.f_hz[1] - lines.f_hz[0]) if lines.f_hz.size > 1 else float(lines.f_hz[0])
    meta = {"run_id": run_id, "axis": "lines", "line_channels": list(channels), "n_periods": lines.n_periods,
            "variance_nan": var_nan}
    return encode_block(data, seq=0, first_sample=0, fs_hz=1.0 / df, channels=names,
                        units=["-"] * len(names), meta=meta)


def decode_lines(payload: bytes) -> tuple[str, LineSpectrum, tuple[str, ...]]:
    """Inverse of :func:`encode_lines`: ``(run_id, lines, channels)``."""
    block = decode_block(payload)
    m = block.meta
    channels = tuple(m["line_channels"])
    n = len(channels)
    if block.n_channels != 3 * n + 1:
        raise ValueError(f"line block has {block.n_channels} rows, expected {3 * n + 1}")
    d = block.data
    var = np.full((n, block.n_samples), np.nan) if m["variance_nan"] else d[1 + 2 * n:].copy()
    return str(m["run_id"]), LineSpectrum(f_hz=d[0].copy(), amplitude=d[1:1 + n] + 1j * d[1 + n:1 + 2 * n],
                                          variance=var, n_periods=int(m["n_periods"])), channels
