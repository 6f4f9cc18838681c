"""The platform node (``bench platform``): excitation -> Stewart platform -> accelerometers, streamed.

Per run (``cmd/start_run``, see :mod:`bench.nodes.common`) it builds the platform stage
(``bench.runs.setup.make_platform_stage``) and, on its main thread, publishes block by block its output
streams in the dataflow graph:

* ``platform/casing``: a0 at the meter origin, physical [m/s^2, rad/s^2] (the meter's input);
* ``platform/accelerometers``: the six leg accelerometers as the DAQ reads them [m/s^2].

It is the source of the chain: as fast as possible, held back by the consumers through congestion
control BLOCK (back-pressure), or paced at the sample clock with ``--realtime`` (block ``[a, a + n)`` is
published at ``(a + n) / fs`` after the start, when real hardware would have it). The last block of a
run carries ``"last": true`` in its header; then the node flushes (the router holds every block) and
reports ``done`` with its counters, the multi-sine crest factor and its stage time.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from bench.nodes.common import Bus, RunNode, RunRecord, RunRequest
from bench.nodes.graph import StreamRates
from bench.runs.setup import make_platform_stage
from bench.transport.params import TransportParams

log = logging.getLogger(__name__)



class PlatformNode(RunNode):
    """The platform's run protocol; :meth:`loop` runs on the process's main thread."""

    name = "platform"

    def __init__(self, node: Bus, rates: StreamRates, realtime: bool = False,
                 idle_poll_s: float = TransportParams.idle_poll_s):
        super().__init__(node, rates)
        self.realtime = realtime
        self.idle_poll_s = idle_poll_s
        """How often the idle main loop looks for a stop request [s] (``[transport] idle_poll_s``)."""
        self._queue: queue.Queue[tuple[RunRecord, Any]] = queue.Queue()
        self._abort_event = threading.Event()
        self.on_progress: Callable[[int], None] | None = None
        """Called with the number of samples after each published block (the in-process progress bar)."""

    def arm(self, req: RunRequest) -> tuple[RunRecord, dict[str, Any]]:
        stage, crest = make_platform_stage(req.setup, req.spec)
        run = RunRecord(req, extra={"blocks": 0, "longest_put_s": 0.0, "realtime": self.realtime, "published": {},
                                   "crest_factor": None if crest is None else [float(c) for c in crest]})
        self._queue.put((run, stage))
        return run, {"crest_factor": run.extra["crest_factor"]}

    def on_abort(self, run: RunRecord) -> None:
        self._abort_event.set()

    def loop(self) -> None:
        """Serve runs until the node is asked to stop."""
        while not self.node.stopping:
            try:
                run, stage = self._queue.get(timeout=self.idle_poll_s)
            except queue.Empty:
                continue
            self._serve(run, stage)

    def serve_pending(self) -> None:
        """Stream every run armed so far, on this thread (the in-process bench's source loop)."""
        while True:
            try:
                run, stage = self._queue.get_nowait()
            except queue.Empty:
                return
            self._serve(run, stage)

    def _serve(self, run: RunRecord, stage) -> None:
        if not run.active:  # superseded before it began
            return
        self._abort_event.clear()
        if not run.active:
            return
        try:
            self._stream(run, stage)
        except Exception as exc:  # a library error: report it, stay up for the next run
            log.exception("run %s failed", run.run_id)
            self.fail(run, f"platform: {type(exc).__name__}: {exc}")

    def _stream(self, run: RunRecord, stage) -> None:
        req = run.request
        fs, n_total, block = req.setup.fs_hz, req.n_total, req.setup.block_size
        pubs = self.publishers(req)
        casing, acc = pubs["casing"], pubs["accelerometers"]
        try:
            with self.lock:
                run.begin()
                self.node.set_state(f"running {run.run_id}")
            t_start = time.monotonic()
            done = 0
            while done < n_total:
                if self.node.stopping or self._abort_event.is_set() or not run.active:
                    return
                n = min(block, n_total - done)
                t0 = time.perf_counter()
                out = stage.process(n)
                run.stage_s += time.perf_counter() - t0
                if self.realtime:
                    delay = t_start + (done + n) / fs - time.monotonic()
                    if delay > 0 and self._abort_event.wait(delay):
                        return
                last = {"last": True} if done + n == n_total else None
                t0 = time.perf_counter()
                casing.put(out.casing_acceleration, meta=last)
                acc.put(out.leg_acceleration_measured, meta=last)
                run.extra["longest_put_s"] = max(run.extra["longest_put_s"], time.perf_counter() - t0)
                done += n
                run.samples = done
                run.extra["blocks"] += 1
                run.extra["published"] = {name: p.samples for name, p in pubs.items()}
                if self.on_progress is not None:
                    self.on_progress(n)
            # The router has every block once the flush returns; only then is the run done here.
            if self.node.flush():
                self.complete(run)
            else:
                self.fail(run, "platform: the router did not confirm the last blocks")
        finally:
            casing.close()
            acc.close()


def serve(bench: str, connect: list[str] | None, listen: list[str] | None, zenoh_config: str | None,
          config: str | None, realtime: bool = False) -> int:
    """Run the platform node until SIGINT/SIGTERM, ``cmd/shutdown`` or the launcher's exit."""
    from bench.nodes.runner import open_node

    with open_node("platform", bench, connect, listen, zenoh_config, config) as (node, rates):
        p = PlatformNode(node, rates, realtime, node.params.idle_poll_s)
        p.ready()
        p.loop()
    return 0
