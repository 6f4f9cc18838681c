"""The run loop of the nodes on the feedback loop (controller -> platform -> controller).

Their input blocks are queued by the subscriber (its own thread on Zenoh, the publisher's call on the
in-memory bus) and processed by the node's loop: :meth:`LoopNode.loop` on the process's main thread,
waiting with the abort and stop checks; :meth:`LoopNode.serve_pending` in process, without waiting, so the
in-process bench runs the loop single-threaded (controller step, platform step, ... until neither has
anything to do) and never recurses through the loop's edge. The queue holds at most what the controller
streams ahead (its lead), so memory stays bounded.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

from bench.nodes.common import Bus, RunNode, RunRecord
from bench.nodes.graph import Stream, StreamRates
from bench.transport.codec import Block, Gap
from bench.transport.params import TransportParams


class LoopNode(RunNode):
    """A node that serves one run at a time from a queue of input blocks (module docstring).

    Subclasses implement :meth:`start` (the run begins: publishers, lead frames), :meth:`take` (one
    input block of the run) and may override :meth:`waiting` (called while no input arrives) and
    :meth:`stop` (the run left the loop: close publishers).
    """

    def __init__(self, node: Bus, rates: StreamRates, source: Stream,
                 idle_poll_s: float = TransportParams.idle_poll_s):
        super().__init__(node, rates)
        self.idle_poll_s = idle_poll_s
        self.source = source
        self._runs: queue.Queue[tuple[RunRecord, Any]] = queue.Queue()
        self._inbox: queue.Queue[tuple[RunRecord, Block | None, Gap | None]] = queue.Queue()
        self._gap: Gap | None = None
        self._abort_event = threading.Event()
        self.current: tuple[RunRecord, Any] | None = None
        self.sub = node.subscriber(source.node, source.name, expected_channels=list(source.channels),
                                   expected_fs=rates.of(source), on_block=self._on_block, on_gap=self._on_gap,
                                   accept=self.belongs)

    # -------------------------------------------------------------- hooks
    def start(self, run: RunRecord, ctx: Any) -> None:
        raise NotImplementedError

    def take(self, run: RunRecord, ctx: Any, block: Block) -> None:
        raise NotImplementedError

    def waiting(self, run: RunRecord, ctx: Any, idle_s: float) -> None:
        """Called by :meth:`loop` while the run waits ``idle_s`` [s] for its next input block."""

    def stop(self, run: RunRecord, ctx: Any) -> None:
        """The run has left the loop (done, failed, aborted or superseded)."""

    # -------------------------------------------------------------- queueing
    def queue_run(self, run: RunRecord, ctx: Any) -> None:
        """Hand an armed run to the loop (from ``arm``)."""
        self._runs.put((run, ctx))

    def on_abort(self, run: RunRecord) -> None:
        self._abort_event.set()

    def _on_gap(self, gap: Gap) -> None:
        # Called just before the block after the gap, on the same thread: that block tells the run.
        self._gap = gap

    def _on_block(self, block: Block) -> None:
        gap, self._gap = self._gap, None
        run = self.run
        if run is not None:
            self._inbox.put((run, block, gap))

    # -------------------------------------------------------------- the loop
    def _begin_next(self) -> bool:
        """Make the newest armed run current (dropping superseded ones); whether one began."""
        began = False
        while True:
            try:
                run, ctx = self._runs.get_nowait()
            except queue.Empty:
                return began
            self._end_current()
            if not run.active:
                continue
            self._abort_event.clear()
            self.current = (run, ctx)
            with self.lock:
                run.begin()
                self.node.set_state(f"running {run.run_id}")
            self._guard(run, ctx, self.start)
            began = True

    def _end_current(self) -> None:
        if self.current is not None:
            run, ctx = self.current
            self.current = None
            self.stop(run, ctx)

    def _guard(self, run: RunRecord, ctx: Any, fn, *args: Any) -> None:
        try:
            fn(run, ctx, *args)
        except Exception as exc:  # a library error: report it, stay up for the next run
            self.fail(run, f"{self.name}: {type(exc).__name__}: {exc}")
        if not run.active:
            self._end_current()

    def _take_one(self, item: tuple[RunRecord, Block | None, Gap | None]) -> None:
        run, block, gap = item
        if self.current is None or self.current[0] is not run:
            self._begin_next()  # its run was armed before its first block could be sent
        if self.current is None or self.current[0] is not run or not run.active:
            return  # a block of a run that has ended or not begun here
        ctx = self.current[1]
        if gap is not None:
            self.fail(run, f"{self.name}: {gap}")
            self._end_current()
            return
        with self.lock:
            self._guard(run, ctx, self.take, block)

    def serve_pending(self) -> bool:
        """Begin armed runs and process every queued block, without waiting (the in-process loop);
        whether anything was done."""
        moved = self._begin_next()
        while True:
            try:
                item = self._inbox.get_nowait()
            except queue.Empty:
                return moved
            self._take_one(item)
            moved = True

    def loop(self) -> None:
        """Serve runs until the node is asked to stop (a node process's main thread)."""
        idle_since = time.monotonic()
        while not self.node.stopping:
            if self._begin_next():
                idle_since = time.monotonic()
            try:
                item = self._inbox.get(timeout=self.idle_poll_s)
            except queue.Empty:
                if self.current is not None:
                    run, ctx = self.current
                    if not run.active or self._abort_event.is_set():
                        self._end_current()
                    else:
                        self._guard(run, ctx, self.waiting, time.monotonic() - idle_since)
                continue
            self._take_one(item)
            idle_since = time.monotonic()
        self._end_current()

    def check_order(self, run: RunRecord, block: Block, expected: int) -> bool:
        """Whether ``block`` starts at sample ``expected`` and carries the end-of-run flag exactly at the
        run's end; otherwise the run fails naming the stream."""
        n_total = run.request.n_total
        if block.first_sample != expected or block.end_sample > n_total:
            self.fail(run, f"{self.name}: block of samples {block.first_sample}..{block.end_sample - 1} on "
                           f"{block.key} does not follow sample {expected} of {n_total}")
            return False
        if (block.meta.get("last") is True) != (block.end_sample == n_total):
            self.fail(run, f"{self.name}: end-of-run flag on {block.key} at sample {block.end_sample} of {n_total}")
            return False
        return True
