"""``bench site --verify``: the virtual instrument driven with the recorded casing accelerations.

The recorded a0 blocks (:class:`~bench.readers.casing_stream.CasingStream`) are resampled to the bench's
rate (:class:`estimator.resample.StreamingResampler`, equal to ``scipy.signal.resample_poly`` on the whole
record) and fed block by block to the campaign's meter (:class:`meter.instrument.MeterInstrument` on the
as-built hardware of ``[meter]``, drive on, as in ``bench.runs.setup.make_meter``). The RMS deviation of its
settled Delta-phi is the measurement. A second run of ``background_s`` with no casing motion measures the
instrument's own Delta-phi noise; its variance is subtracted (as a lab subtracts a background). Both
streams are bounded in memory: one block at a time.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.config import build
from bench.readers.casing_stream import CasingStream
from bench.runs.setup import lab_setup
from bench.site_params import SiteVerifyParams
from estimator.phase_statistics import StreamingMoments
from estimator.resample import StreamingResampler, rational_ratio
from meter.instrument import MeterInstrument


@dataclass(frozen=True)
class VerifyResult:
    """Measured RMS Delta-phi of the virtual instrument on the site record.

    Attributes
    ----------
    delta_phi_rms_rad : float
        RMS deviation of the settled Delta-phi with the site's casing motion [rad].
    background_rms_rad : float
        The same with no casing motion [rad].
    corrected_rms_rad : float
        sqrt(driven^2 - background^2) [rad] (NaN if the background is the larger).
    n_samples, n_background : int
        Settled Delta-phi samples of each run.
    fs_hz : float
        The instrument's rate [Hz]; up, down the resampling ratio from the recordings' rate.
    """

    delta_phi_rms_rad: float
    background_rms_rad: float
    corrected_rms_rad: float
    n_samples: int
    n_background: int
    fs_hz: float
    up: int
    down: int


def _drive(inst: MeterInstrument, blocks: Iterator[np.ndarray]) -> StreamingMoments:
    m = StreamingMoments()
    for a0 in blocks:
        if a0.shape[1] == 0:
            continue
        out = inst.process(a0)
        m.update(out.delta_phi[out.settled])
    return m


def _instrument(setup) -> MeterInstrument:
    return MeterInstrument(setup.as_built, setup.drive, setup.lowpass, setup.demodulator, setup.sensors,
                           setup.fs_hz, setup.sensitivity_rad_s_per_kg, setup.flow_kg_s)


def verify_site(stream: CasingStream, cfg: Mapping[str, Any]) -> VerifyResult:
    """Drive the virtual meter with the recordings (module docstring)."""
    setup = lab_setup(cfg)
    params = build(SiteVerifyParams, cfg["site"]["verify"], "site.verify")
    up, down = rational_ratio(stream.info.fs_hz, setup.fs_hz)
    block = params.block_samples

    def resampled() -> Iterator[np.ndarray]:
        rs = StreamingResampler(up, down, 6)
        pending = np.zeros((6, 0))
        for blocks in stream.records():
            for a0 in blocks:
                pending = np.concatenate([pending, rs.process(a0)], axis=1)
                while pending.shape[1] >= block:
                    yield pending[:, :block]
                    pending = pending[:, block:]
        yield np.concatenate([pending, rs.flush()], axis=1)

    driven = _drive(_instrument(setup), resampled())
    n_bg = int(round(params.background_s * setup.fs_hz)) + int(np.ceil(setup.drive.settle_time_s * setup.fs_hz))

    def quiet() -> Iterator[np.ndarray]:
        for start in range(0, n_bg, block):
            yield np.zeros((6, min(block, n_bg - start)))

    background = _drive(_instrument(setup), quiet())
    if driven.n == 0:
        raise ValueError("the record is shorter than the instrument's settling time: no settled Delta-phi")
    d, b = driven.std, background.std
    return VerifyResult(delta_phi_rms_rad=d, background_rms_rad=b,
                        corrected_rms_rad=float(np.sqrt(d * d - b * b)) if d > b else float("nan"),
                        n_samples=driven.n, n_background=background.n, fs_hz=setup.fs_hz, up=up, down=down)
