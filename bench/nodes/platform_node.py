"""The platform node (``bench platform``): the hardware. Coil current drive in, casing motion and leg
accelerometers out.

Per run (``cmd/start_run``, see :mod:`bench.nodes.common`) it builds the platform stage
(``bench.runs.setup.make_platform_stage``) and waits for its input in the dataflow graph,
``controller/drive`` (six coil current commands [A] at fs). Each drive block goes through the platform,
and the node publishes on its output streams:

* ``platform/casing``: a0 at the meter origin, physical [m/s^2, rad/s^2] (the meter's input);
* ``platform/accelerometers``: the six leg accelerometers as the DAQ reads them [m/s^2] (to the
  estimator, and back to the controller: the feedback edge).

It never invents drive: it waits for it on its main thread (:mod:`bench.nodes.loop_node`), with the
abort and stop checks; a run whose drive stops for ``[transport] drive_wait_s`` fails naming the stream.
The accelerometers go out with every drive block (the controller's feedback loop waits for them); the
casing motion, which no loop waits for, is gathered into blocks on the ``block_size`` grid (one per
``block_size`` samples, the last one what is left), so the meter and the streams after it carry as few
blocks as an open-loop run's whatever the controller's lead. With ``--realtime`` block ``[a, a + n)``
is published at ``(a + n) / fs`` after the first drive block, when real hardware would have it. The
last block of a run carries ``"last": true``; then the node flushes (the router holds every block) and reports ``done`` with its counters and stage time.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.nodes.common import Bus, RunRecord, RunRequest
from bench.nodes.graph import GRAPH, StreamRates
from bench.nodes.loop_node import LoopNode
from bench.runs.setup import make_platform_stage
from bench.runs.stages import PlatformStage
from bench.transport.codec import Block
from bench.transport.params import TransportParams

log = logging.getLogger(__name__)


@dataclass
class _Streaming:
    stage: PlatformStage
    pubs: dict[str, Any] = field(default_factory=dict)
    t_start: float | None = None
    casing: list[Any] = field(default_factory=list)
    """Casing samples of the current ``block_size`` grid block, not yet published."""


class PlatformNode(LoopNode):
    """The platform's run protocol; :meth:`loop` runs on the process's main thread."""

    name = "platform"

    def __init__(self, node: Bus, rates: StreamRates, realtime: bool = False,
                 idle_poll_s: float = TransportParams.idle_poll_s):
        (source,) = GRAPH.inputs(self.name)
        super().__init__(node, rates, source, idle_poll_s)
        self.realtime = realtime
        self.on_progress: Callable[[int], None] | None = None
        """Called with the number of samples after each published block (the in-process progress bar)."""

    def arm(self, req: RunRequest) -> tuple[RunRecord, dict[str, Any]]:
        stage = make_platform_stage(req.setup, req.spec)
        run = RunRecord(req, extra={"blocks": 0, "longest_put_s": 0.0, "realtime": self.realtime, "published": {},
                                   "streams": {self.source.path: {"blocks": 0, "samples": 0, "last": False}}})
        self.queue_run(run, _Streaming(stage))
        return run, {}

    def start(self, run: RunRecord, ctx: _Streaming) -> None:
        ctx.pubs = self.publishers(run.request)

    def stop(self, run: RunRecord, ctx: _Streaming) -> None:
        for p in ctx.pubs.values():
            p.close()

    def waiting(self, run: RunRecord, ctx: _Streaming, idle_s: float) -> None:
        if idle_s >= self.node.params.drive_wait_s:
            self.fail(run, f"platform: no drive on {self.source.path} for {idle_s:.0f} s at sample {run.samples} "
                           f"of {run.request.n_total} ([transport] drive_wait_s)")

    def _put_casing(self, run: RunRecord, ctx: _Streaming, block: Block, casing: np.ndarray) -> None:
        """Publish the casing motion held so far plus ``casing`` (the samples of ``block``) in blocks
        that end on the ``block_size`` grid (or at the run's end); hold the rest."""
        grid, n_total = run.request.setup.block_size, run.request.n_total
        a = block.end_sample - sum(c.shape[1] for c in ctx.casing) - casing.shape[1]
        end = block.end_sample
        cut = min(n_total, (a // grid + 1) * grid)
        if end < cut:  # a copy: the stage may reuse its output arrays on the next block
            ctx.casing.append(np.array(casing, dtype=np.float64))
            return
        held, ctx.casing = [*ctx.casing, casing], []
        data = held[0] if len(held) == 1 else np.concatenate(held, axis=1)
        while a < end:
            cut = min(n_total, (a // grid + 1) * grid)
            if cut > end:
                ctx.casing.append(np.array(data, dtype=np.float64))
                return
            piece, data = data[:, :cut - a], data[:, cut - a:]
            ctx.pubs["casing"].put(np.ascontiguousarray(piece), meta={"last": True} if cut == n_total else None)
            a = cut

    def take(self, run: RunRecord, ctx: _Streaming, block: Block) -> None:
        if not self.check_order(run, block, run.samples):
            return
        got = run.extra["streams"][self.source.path]
        got["blocks"] += 1
        got["samples"] += block.n_samples
        last = block.end_sample == run.request.n_total
        got["last"] = last
        n = block.n_samples
        with run.stage():
            out = ctx.stage.process(block.data)
        if self.realtime:
            if ctx.t_start is None:
                ctx.t_start = time.monotonic() - block.first_sample / run.request.setup.fs_hz
            delay = ctx.t_start + block.end_sample / run.request.setup.fs_hz - time.monotonic()
            if delay > 0 and self._abort_event.wait(delay):
                return
        flag = {"last": True} if last else None
        t0 = time.perf_counter()
        ctx.pubs["accelerometers"].put(out.leg_acceleration_measured, meta=flag)
        self._put_casing(run, ctx, block, out.casing_acceleration)
        run.extra["longest_put_s"] = max(run.extra["longest_put_s"], time.perf_counter() - t0)
        run.samples = block.end_sample
        run.extra["blocks"] += 1
        run.extra["published"] = {name: p.samples for name, p in ctx.pubs.items()}
        if self.on_progress is not None:
            self.on_progress(n)
        if last:
            # The router has every block once the flush returns; only then is the run done here.
            if self.node.flush():
                self.complete(run)
            else:
                self.fail(run, "platform: the router did not confirm the last blocks")


def serve(bench: str, connect: list[str] | None, listen: list[str] | None, zenoh_config: str | None,
          config: str | None, realtime: bool = False) -> int:
    """Run the platform node until SIGINT/SIGTERM, ``cmd/shutdown`` or the launcher's exit."""
    from bench.nodes.runner import open_node

    with open_node("platform", bench, connect, listen, zenoh_config, config,
                   compiled_kernels=True) as (node, rates):
        p = PlatformNode(node, rates, realtime, node.params.idle_poll_s)
        p.ready()
        p.loop()
    return 0
