"""Show the bench's streams in Rerun while the nodes run (``bench up --rerun``, every ``bench reproduce``).

A client of the bench subscribes to the streams that the dataflow graph gives a Rerun entity, and logs
them through :class:`bench.recording.view.RerunRecorder` (decimated for display, the saved layout). It
subscribes through the executor's bus, so the in-process run and the run through the node processes
record the same streams. Runs follow each other on the time line: a new ``run_id`` starts at the next
whole second after the previous run's last sample. Like ``bench tap``, it is one more consumer of the
streams: its work per block is small (decimation), so it does not hold the bench back.
"""

from __future__ import annotations

import logging
import math
import threading
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench.nodes.graph import GRAPH, Rate, Stream, StreamRates
from bench.recording.view import RerunParams, RerunRecorder
from bench.transport.codec import Block

log = logging.getLogger(__name__)

Subscribe = Callable[..., Any]
"""``subscribe(node, stream, expected_channels=..., expected_fs=..., on_block=...)`` -> a subscriber
with ``close()`` (``NodeExecutor.subscriber``, ``InProcessExecutor.subscriber``)."""


class RerunBridge:
    """Subscribe to the bench's streams and log them to Rerun; a context manager.

    Parameters
    ----------
    subscribe : callable
        Opens one subscription on the bench (:data:`Subscribe`).
    bench : str
        Bench name (names the recording).
    rates : StreamRates
        The bench's stream rates (every block is checked against them).
    params : RerunParams
        The ``[rerun]`` section.
    rrd_path : path, optional
        Also (or, with ``live=False``, only) record to this file.
    live : bool
        Stream to a live viewer (``[rerun] live_mode``).
    """

    def __init__(self, subscribe: Subscribe, bench: str, rates: StreamRates, params: RerunParams,
                 rrd_path: str | Path | None = None, live: bool = True):
        self._subscribe = subscribe
        self.bench = bench
        self.rates = rates
        self.recorder = RerunRecorder("cmfm-bench", f"{bench}-{uuid.uuid4().hex[:8]}",
                                      None if rrd_path is None else Path(rrd_path), live, None, params,
                                      quiet=not live)
        self._lock = threading.Lock()
        self._offsets: dict[str, float] = {}
        self._t_max = 0.0
        self._subs: list[Any] = []
        self.blocks = 0

    def __enter__(self) -> RerunBridge:
        self.recorder.open()
        for s in GRAPH.streams:
            if s.rerun:
                self._subs.append(self._subscribe(s.node, s.name, expected_channels=list(s.channels),
                                                  expected_fs=self.rates.of(s),
                                                  on_block=lambda block, s=s: self._on_block(s, block)))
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

    def _on_block(self, stream: Stream, block: Block) -> None:
        with self._lock:
            try:
                offset = self._offset(str(block.meta.get("run_id", "")))
                if stream.rate is Rate.SPECTRUM:
                    f = np.arange(block.n_samples) * float(block.meta["df_hz"])
                    for entity, a, b in stream.rerun:
                        self.recorder.log_spectrum(entity, f, block.data[a:b], kind="psd",
                                                   channel_names=stream.channels[a:b])
                else:
                    t0 = offset + block.first_sample / block.fs_hz
                    for entity, a, b in stream.rerun:
                        self.recorder.log_time_block(entity, t0, block.fs_hz, block.data[a:b], block.channels[a:b])
                    self._t_max = max(self._t_max, offset + block.end_sample / block.fs_hz)
                self.blocks += 1
            except Exception:  # a display problem must not stop the stream
                log.exception("rerun bridge: cannot show a block of %s", block.key)
