"""The meter node (``bench meter``): casing motion in, the as-built meter's signals out.

Subscribes to its inputs in the dataflow graph (``platform/casing``: 6 channels at fs, validated by the
subscriber) and, per run, feeds each block to the meter's step (``bench.runs.setup.make_meter``),
publishing one block per input block on each of its output streams in the graph (``meter/sensors``,
``meter/casing_accelerometers``, and with the drive on ``meter/drive`` and ``meter/phase``; a block
whose input yields no Delta-phi output publishes nothing on ``meter/phase``).

Work is done on the subscriber's own thread, so a slow meter back-pressures the platform. A gap or a
block out of place on the input ends the run with an error naming the key; the node stays up.
"""

from __future__ import annotations

import logging
from typing import Any

from bench.nodes.common import Bus, RunNode, RunRecord, RunRequest
from bench.nodes.graph import GRAPH, StreamRates
from bench.runs.setup import make_meter
from bench.transport.codec import Block, Gap

log = logging.getLogger(__name__)


class MeterNode(RunNode):
    """The meter's run protocol; blocks arrive on the input subscriber's thread."""

    name = "meter"

    def __init__(self, node: Bus, rates: StreamRates):
        super().__init__(node, rates)
        self._step = None
        self._pubs: dict[str, Any] = {}
        self._gap: Gap | None = None
        (source,) = GRAPH.inputs(self.name)
        self.source = source
        self.sub = node.subscriber(source.node, source.name, expected_channels=list(source.channels),
                                   expected_fs=rates.of(source), on_block=self._on_block, on_gap=self._on_gap,
                                   accept=self.belongs, capacity=node.params.grid_subscriber_capacity)

    def arm(self, req: RunRequest) -> tuple[RunRecord, dict[str, Any]]:
        self._close()
        self._step = make_meter(req.setup, req.spec)
        self._pubs = self.publishers(req)
        run = RunRecord(req, extra={"blocks": 0, "drive_on": req.spec.drive_on,
                                    "published": {name: 0 for name in self._pubs},
                                    "streams": {self.source.path: {"blocks": 0, "samples": 0, "last": False}}})
        return run, {"drive_on": req.spec.drive_on, "streams": sorted(self._pubs)}

    def _close(self) -> None:
        for p in self._pubs.values():
            p.close()
        self._pubs = {}
        self._step = None

    def on_abort(self, run: RunRecord) -> None:
        self._close()

    def _on_gap(self, gap: Gap) -> None:
        # Called just before the block after the gap, on the same thread: that block tells the run.
        self._gap = gap

    def _on_block(self, block: Block) -> None:
        with self.lock:
            gap, self._gap = self._gap, None
            run = self.current(block.meta)
            if run is None:
                return
            n_total = run.request.n_total
            if gap is not None:
                self.fail(run, f"meter: {gap}")
                return
            if block.first_sample != run.samples or block.end_sample > n_total:
                self.fail(run, f"meter: block of samples {block.first_sample}..{block.end_sample - 1} on "
                               f"{block.key} does not follow sample {run.samples} of {n_total}")
                return
            last = block.meta.get("last") is True
            if last != (block.end_sample == n_total):
                self.fail(run, f"meter: end-of-run flag on {block.key} at sample {block.end_sample} of {n_total}")
                return
            run.begin()
            self.node.set_state(f"running {run.run_id}")
            try:
                with run.stage():
                    outputs, phase_index = self._step.process(block.data)
            except (RuntimeError, ValueError) as exc:  # the library's own failure (e.g. the drive's start-up)
                self.fail(run, f"meter: {exc}")
                return
            flag = {"last": True} if last else None
            phase = self._pubs.get("phase")
            if phase is not None and phase_index.size and phase_index[0] != self.rates.output_decimation * phase.next_sample:
                self.fail(run, f"meter: Delta-phi output at sample {phase_index[0]} is not output "
                               f"{phase.next_sample} x {self.rates.output_decimation}")
                return
            for name, pub in self._pubs.items():
                data = outputs[name]
                if data.shape[1]:
                    pub.put(data, meta=flag)
                run.extra["published"][name] = pub.samples
            run.samples = block.end_sample
            run.extra["blocks"] += 1
            got = run.extra["streams"][self.source.path]
            got["blocks"] += 1
            got["samples"] += block.n_samples
            got["last"] = last
            if last:
                if self.node.flush():
                    self.complete(run)
                else:
                    self.fail(run, "meter: the router did not confirm the last blocks")


def serve(bench: str, connect: list[str] | None, listen: list[str] | None, zenoh_config: str | None,
          config: str | None) -> int:
    """Run the meter node until SIGINT/SIGTERM, ``cmd/shutdown`` or the launcher's exit."""
    from bench.nodes.runner import open_node

    with open_node("meter", bench, connect, listen, zenoh_config, config, compiled_kernels=True) as (node, rates):
        m = MeterNode(node, rates)
        m.ready()
        node.wait()
    return 0
