"""``bench up --rerun``: show the bench's streams in Rerun while the nodes run.

A client of the bench (in the ``bench up`` process) subscribes to the nodes' streams and logs them
through :class:`bench.recording.view.RerunRecorder` (decimated for display, the saved layout): leg
accelerometers, casing motion, sensors, drive, Delta-phi and flow over time, and the estimator's partial
PSDs. Runs follow each other on the time line: a new ``run_id`` starts at the next whole second after
the previous run's last sample. Like ``bench tap``, it is one more consumer of the streams: its work per
block is small (decimation), so it does not hold the bench back.
"""

from __future__ import annotations

import logging
import math
import threading
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bench.recording import blueprint as bp
from bench.nodes.common import (
    ESTIMATOR_PSD,
    METER_DRIVE,
    METER_PHASE,
    METER_SENSORS,
    PLATFORM_ACCELEROMETERS,
    PLATFORM_CASING,
    StreamLayout,
    StreamRates,
)
from bench.recording.view import RerunRecorder, rerun_params
from bench.transport import keys
from bench.transport.codec import Block
from bench.transport.streams import StreamSubscriber

log = logging.getLogger(__name__)

#: Time-series streams and the entities (with the channel rows) they are shown on.
TIME_ENTITIES: dict[str, tuple[tuple[str, slice], ...]] = {
    PLATFORM_ACCELEROMETERS.path: ((bp.LEG_ACCELEROMETERS, slice(0, 6)),),
    PLATFORM_CASING.path: ((bp.CASING_LINEAR, slice(0, 3)), (bp.CASING_ANGULAR, slice(3, 6))),
    METER_SENSORS.path: ((bp.SENSORS, slice(0, 2)),),
    METER_DRIVE.path: ((bp.DRIVE, slice(0, 2)),),
    METER_PHASE.path: ((bp.PHASE, slice(0, 1)), (bp.FLOW, slice(1, 2))),
}
LAYOUTS: tuple[StreamLayout, ...] = (PLATFORM_ACCELEROMETERS, PLATFORM_CASING, METER_SENSORS, METER_DRIVE,
                                     METER_PHASE, ESTIMATOR_PSD)


class RerunBridge:
    """Subscribe to the bench's streams and log them to Rerun; a context manager.

    Parameters
    ----------
    session
        An open zenoh session of the bench.
    bench : str
        Bench name.
    cfg : mapping
        The bench config (``[rerun]`` and the stream rates).
    rrd_path : path, optional
        Also (or, with ``live=False``, only) record to this file.
    live : bool
        Stream to a live viewer (``[rerun] live_mode``).
    """

    def __init__(self, session, bench: str, cfg: Mapping[str, Any], rrd_path: str | Path | None = None,
                 live: bool = True):
        self.session = session
        self.bench = bench
        self.rates = StreamRates.from_config(cfg)
        self.recorder = RerunRecorder("cmfm-bench", f"up-{bench}-{uuid.uuid4().hex[:8]}",
                                      None if rrd_path is None else Path(rrd_path), live, None, rerun_params(cfg))
        self._lock = threading.Lock()
        self._offsets: dict[str, float] = {}
        self._t_max = 0.0
        self._subs: list[StreamSubscriber] = []
        self.blocks = 0

    def __enter__(self) -> RerunBridge:
        self.recorder.open()
        for lay in LAYOUTS:
            fs = None if lay is ESTIMATOR_PSD else self.rates.of(lay)
            self._subs.append(StreamSubscriber(
                self.session, keys.stream(self.bench, lay.node, lay.name), expected_channels=list(lay.channels),
                expected_fs=fs, on_block=lambda block, lay=lay: self._on_block(lay, block)))
        return self

    def __exit__(self, *exc: object) -> None:
        for sub in self._subs:
            sub.close()
        self._subs.clear()
        self.recorder.close()

    def _offset(self, run_id: str) -> float:
        if run_id not in self._offsets:
            self._offsets[run_id] = float(math.ceil(self._t_max))
            self.recorder.log_text(f"run {run_id}", t_s=self._offsets[run_id])
        return self._offsets[run_id]

    def _on_block(self, layout: StreamLayout, block: Block) -> None:
        with self._lock:
            try:
                offset = self._offset(str(block.meta.get("run_id", "")))
                if layout is ESTIMATOR_PSD:
                    f = np.arange(block.n_samples) * float(block.meta["df_hz"])
                    self.recorder.log_spectrum("psd/casing", f, block.data[:6], kind="psd",
                                               channel_names=ESTIMATOR_PSD.channels[:6])
                    self.recorder.log_spectrum("psd/act_cor", f, block.data[6:], kind="psd",
                                               channel_names=ESTIMATOR_PSD.channels[6:])
                else:
                    t0 = offset + block.first_sample / block.fs_hz
                    for entity, rows in TIME_ENTITIES[layout.path]:
                        self.recorder.log_time_block(entity, t0, block.fs_hz, block.data[rows],
                                                     block.channels[rows])
                    self._t_max = max(self._t_max, offset + block.end_sample / block.fs_hz)
                self.blocks += 1
            except Exception:  # a display problem must not stop the stream
                log.exception("rerun bridge: cannot show a block of %s", block.key)
