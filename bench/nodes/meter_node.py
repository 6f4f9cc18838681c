"""The meter node (``bench meter``): casing motion in, the as-built meter's signals out.

Subscribes to ``platform/casing`` (6 channels at fs, validated by the subscriber) and, per run, feeds
each block to the meter built exactly as ``bench.runs.setup.make_meter`` builds it, publishing one block
per input block on:

* ``meter/sensors``: s1, s2 [m] as measured;
* ``meter/casing_accelerometers``: a0 at the meter origin as the casing's own accelerometers would
  measure it: the physical a0 plus white noise at the platform accelerometers' level
  (``[platform.accelerometer] noise_asd_m_s2_rthz``), seeded from ``[platform.accelerometer] seed`` and
  the run's seed (an extra stream: the estimator does not use it);
* ``meter/drive``: drive moment [N m] and drive (PLL) frequency [Hz] (drive on only);
* ``meter/phase``: Delta-phi [rad] and flow [kg/s] at fs / output_decimation (drive on only; a block
  whose input yields no output sample publishes nothing here).

Work is done on the subscriber's own thread, so a slow meter back-pressures the platform. A gap or a
block out of place on the input ends the run with an error naming the key; the node stays up.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from bench.runs.setup import TubeOnly, make_meter
from bench.nodes.common import (
    METER_CASING_ACCELEROMETERS,
    METER_DRIVE,
    METER_PHASE,
    METER_SENSORS,
    PLATFORM_CASING,
    RunNode,
    RunRequest,
    RunState,
    StreamRates,
)
from bench.transport.codec import Block, Gap
from bench.transport.node import Node
from stewart.accelerometers import CasingAccelerometers

log = logging.getLogger(__name__)

CASING_NOISE_STREAM = 1
"""Third word of the casing-accelerometer noise seed [accelerometer seed, run seed, this]: keeps the
stream apart from the leg accelerometers' generator, which is seeded with the accelerometer seed alone."""


class MeterRun:
    """The objects and publishers of one run."""

    def __init__(self, node: Node, req: RunRequest, rates: StreamRates):
        setup, spec = req.setup, req.spec
        self.meter = make_meter(setup, spec)
        acc = setup.platform.accelerometer
        self.casing_acc = CasingAccelerometers(acc.noise_asd_m_s2_rthz, setup.fs_hz,
                                               [acc.seed, spec.seed, CASING_NOISE_STREAM])
        self.decimation = rates.output_decimation
        meta = {"run_id": req.run_id}
        pubs = [METER_SENSORS, METER_CASING_ACCELEROMETERS]
        if not isinstance(self.meter, TubeOnly):
            pubs += [METER_DRIVE, METER_PHASE]
        self.pubs = {lay.name: node.publisher(lay.name, lay.channels, lay.units, rates.of(lay), meta=meta)
                     for lay in pubs}

    def close(self) -> None:
        for p in self.pubs.values():
            p.close()


class MeterNode(RunNode):
    """The meter's run protocol; blocks arrive on the ``platform/casing`` subscriber's thread."""

    name = "meter"

    def __init__(self, node: Node, rates: StreamRates):
        super().__init__(node, rates)
        self._objects: MeterRun | None = None
        self._gap: Gap | None = None
        self.sub = node.subscriber(PLATFORM_CASING.node, PLATFORM_CASING.name,
                                   expected_channels=list(PLATFORM_CASING.channels),
                                   expected_fs=rates.of(PLATFORM_CASING), on_block=self._on_block,
                                   on_gap=self._on_gap)

    def arm(self, req: RunRequest) -> tuple[RunState, dict[str, Any]]:
        if self._objects is not None:
            self._objects.close()
        self._objects = MeterRun(self.node, req, self.rates)
        run = RunState(req, extra={"blocks": 0, "drive_on": req.spec.drive_on,
                                   "published": {name: 0 for name in self._objects.pubs}})
        return run, {"drive_on": req.spec.drive_on, "streams": sorted(self._objects.pubs)}

    def on_abort(self, run: RunState) -> None:
        if self._objects is not None:
            self._objects.close()
            self._objects = None

    def _on_gap(self, gap: Gap) -> None:
        # Called just before the block after the gap, on the same thread: that block tells the run.
        self._gap = gap

    def _on_block(self, block: Block) -> None:
        with self.lock:
            gap, self._gap = self._gap, None
            run = self.current(block.meta)
            if run is None:
                return
            objs = self._objects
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
            t0 = time.perf_counter()
            a0 = block.data
            if isinstance(objs.meter, TubeOnly):
                sensors, m = objs.meter.process(a0), None
            else:
                m = objs.meter.process(a0)
                sensors = np.vstack([m.s1, m.s2])
            measured = objs.casing_acc.process(a0)
            run.stage_s += time.perf_counter() - t0
            flag = {"last": True} if last else None
            pubs = objs.pubs
            pubs["sensors"].put(sensors, meta=flag)
            pubs["casing_accelerometers"].put(measured, meta=flag)
            if m is not None:
                pubs["drive"].put(np.vstack([m.drive_moment, m.drive_frequency_hz]), meta=flag)
                if m.output_index.size:
                    phase = pubs["phase"]
                    if m.output_index[0] != objs.decimation * phase.next_sample:
                        self.fail(run, f"meter: Delta-phi output at sample {m.output_index[0]} is not "
                                       f"output {phase.next_sample} x {objs.decimation}")
                        return
                    phase.put(np.vstack([m.delta_phi, m.flow]), meta=flag)
            for name, p in pubs.items():
                run.extra["published"][name] = p.samples
            run.samples = block.end_sample
            run.extra["blocks"] += 1
            if last:
                if self.node.flush():
                    self.complete(run)
                else:
                    self.fail(run, "meter: the router did not confirm the last blocks")


def serve(bench: str, connect: list[str] | None, listen: list[str] | None, zenoh_config: str | None,
          config: str | None) -> int:
    """Run the meter node until SIGINT/SIGTERM, ``cmd/shutdown`` or the launcher's exit."""
    from bench.nodes.runner import open_node

    with open_node("meter", bench, connect, listen, zenoh_config, config) as (node, rates):
        m = MeterNode(node, rates)
        m.ready()
        node.wait()
    return 0
