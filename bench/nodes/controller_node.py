"""The controller node (``bench controller``): leg accelerometers in, the coils' current drive out.

The shaker controller of the bench, a node of its own between ``platform/accelerometers`` and
``controller/drive`` so that either side can be replaced by hardware. Per run (``cmd/start_run``, see
:mod:`bench.nodes.common`) it builds the run's program from the run spec
(:func:`bench.runs.programs.run_program`) and, on its main thread (:mod:`bench.nodes.loop_node`):

1. streams the drive the program has ready at once: its lead frames, which start the run (the controller
   is the source of the graph's start order, armed last);
2. feeds every accelerometer block that comes back to the program (``observe``) and streams the drive
   that has become ready: up to ``[transport] drive_lead_blocks`` blocks of ``block_size`` past the
   samples observed wherever the drive is already determined (an open-loop program's always is; a
   closed-loop program's within a drive's frozen periods), and never less than the program's lead
   (``[controller] lead_s``) past them. It goes in blocks cut on the ``block_size`` grid and at the
   program's next unlock (``next_unlock``: the sample up to which the program must observe before it
   can compute its next drive). So the loop carries 1 s blocks, about two in flight, and at each drive
   change the platform computes the lead past the unlock while the controller computes the new drive;
3. once every accelerometer sample of the run is observed, reports ``done`` with the program's
   ``accuracy`` and ``schedule`` in its run status.

A :class:`vibration_control.ControlAbort` from the program ends the run with the error
``controller: abort: <its message>`` (the executor stops the run on it; no table is written).
The node uses only its drive and the six accelerometers: it never sees the platform model.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.nodes.common import Bus, RunRecord, RunRequest
from bench.nodes.graph import GRAPH, StreamRates
from bench.nodes.loop_node import LoopNode
from bench.runs.programs import Program, run_program
from bench.transport.codec import Block
from bench.transport.params import TransportParams
from vibration_control import ControlAbort

log = logging.getLogger(__name__)

ABORT_PREFIX = "controller: abort: "
"""How a control abort's error begins (the executor reports it as it is)."""


@dataclass
class _Control:
    program: Program
    pubs: dict[str, Any] = field(default_factory=dict)
    emitted: int = 0


class ControllerNode(LoopNode):
    """The controller's run protocol; :meth:`loop` runs on the process's main thread."""

    name = "controller"

    def __init__(self, node: Bus, rates: StreamRates, idle_poll_s: float = TransportParams.idle_poll_s):
        (source,) = GRAPH.inputs(self.name)
        super().__init__(node, rates, source, idle_poll_s)

    def arm(self, req: RunRequest) -> tuple[RunRecord, dict[str, Any]]:
        lead = self.node.params.drive_lead_blocks * req.setup.block_size
        program = run_program(req.setup, req.spec, req.n_total, lead)
        crest = getattr(program, "crest_factor", None)
        schedule = program.schedule.as_dict()
        run = RunRecord(req, extra={"blocks": 0, "published": {}, "accuracy": None, "schedule": schedule,
                                   "crest_factor": None if crest is None else [float(c) for c in crest],
                                   "streams": {self.source.path: {"blocks": 0, "samples": 0, "last": False}}})
        self.queue_run(run, _Control(program))
        return run, {"crest_factor": run.extra["crest_factor"], "schedule": schedule}

    def start(self, run: RunRecord, ctx: _Control) -> None:
        ctx.pubs = self.publishers(run.request)
        self._emit(run, ctx)

    def stop(self, run: RunRecord, ctx: _Control) -> None:
        for p in ctx.pubs.values():
            p.close()

    def take(self, run: RunRecord, ctx: _Control, block: Block) -> None:
        if not self.check_order(run, block, run.samples):
            return
        got = run.extra["streams"][self.source.path]
        got["blocks"] += 1
        got["samples"] += block.n_samples
        got["last"] = block.end_sample == run.request.n_total
        try:
            with run.stage():
                ctx.program.observe(block.data)
        except ControlAbort as exc:
            msg = str(exc)
            self.fail(run, msg if msg.startswith(ABORT_PREFIX) else f"{ABORT_PREFIX}{msg}")
            return
        run.samples = block.end_sample
        self._emit(run, ctx)
        if got["last"]:
            run.extra["accuracy"] = ctx.program.accuracy()
            if ctx.emitted != run.request.n_total:
                self.fail(run, f"controller: the program drove {ctx.emitted} of {run.request.n_total} samples")
            elif self.node.flush():
                self.complete(run)
            else:
                self.fail(run, "controller: the router did not confirm the last blocks")

    def waiting(self, run: RunRecord, ctx: _Control, idle_s: float) -> None:
        if idle_s >= self.node.params.drive_wait_s:
            self.fail(run, f"controller: no block on {self.source.path} for {idle_s:.0f} s at sample "
                           f"{run.samples} of {run.request.n_total} ([transport] drive_wait_s)")

    def _emit(self, run: RunRecord, ctx: _Control) -> None:
        """Stream the drive the program has ready, up to ``drive_lead_blocks`` blocks past the observed
        samples, in blocks cut on the ``block_size`` grid and at the program's next unlock (module
        docstring; the results do not depend on the block boundaries)."""
        n_total, grid = run.request.n_total, run.request.setup.block_size
        with run.stage():
            drive = ctx.program.drive_ready(self.node.params.drive_lead_blocks * grid)
        if ctx.emitted + drive.shape[1] > n_total:
            raise ValueError(f"the program drove {ctx.emitted + drive.shape[1]} samples of a run of {n_total}")
        unlock = ctx.program.next_unlock
        pub = ctx.pubs["drive"]
        start, end = ctx.emitted, ctx.emitted + drive.shape[1]
        a = start
        while a < end:
            b = min(end, (a // grid + 1) * grid)
            if unlock is not None and a < unlock < b:
                b = unlock  # the controller observes up to here while the platform computes the rest
            pub.put(np.ascontiguousarray(drive[:, a - start:b - start]), meta={"last": True} if b == n_total else None)
            run.extra["blocks"] += 1
            a = ctx.emitted = b
        run.extra["published"] = {name: p.samples for name, p in ctx.pubs.items()}


def serve(bench: str, connect: list[str] | None, listen: list[str] | None, zenoh_config: str | None,
          config: str | None) -> int:
    """Run the controller node until SIGINT/SIGTERM, ``cmd/shutdown`` or the launcher's exit."""
    from bench.nodes.runner import open_node

    with open_node("controller", bench, connect, listen, zenoh_config, config) as (node, rates):
        c = ControllerNode(node, rates, node.params.idle_poll_s)
        c.ready()
        c.loop()
    return 0
