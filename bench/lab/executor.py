"""One run of the campaign, whatever carries it: the node processes on Zenoh, or the same node code in
this process on the in-memory bus.

:func:`execute_run` is the one execution path. It talks to the bench through a :class:`BenchClient`:

1. ``cmd/start_run`` to every node but the source at once (:meth:`BenchClient.call_each`: they prepare
   side by side), then to the source (the dataflow graph's start order ends with it); a node that refuses
   (bad config or command) raises :class:`RunIncomplete` naming it and why;
2. let the source stream (:meth:`BenchClient.drive`: in process, the controller's and the platform's loops
   run here),
   watching liveliness and ``cmd/run_status``: a node that reports an error, or is lost, ends the run;
3. check that every stream the graph marks as needed arrived complete: the producer's published count
   and each consumer's received count against the run's sample count (:func:`check_complete`);
4. fetch the estimator's result (the ``estimator/result`` block, decoded) and return the
   :class:`~bench.runs.setup.RunResult` (stage times as measured by the nodes).

On any failure the nodes' runs are aborted and :class:`RunIncomplete` is raised, so no table is written
from partial data. :class:`InProcessExecutor` is the in-memory bench; ``bench.lab.node_executor`` is the
Zenoh one.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import replace
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from bench.config import build
from bench.errors import RunFailed
from bench.nodes.common import NODE_NAMES, START_ORDER, setup_payload, stream_rates
from bench.nodes.controller_node import ABORT_PREFIX, ControllerNode
from bench.nodes.estimator_node import RESULT_STREAM, EstimatorNode, decode_result
from bench.nodes.graph import GRAPH, StreamRates
from bench.nodes.memory_bus import MemoryHub
from bench.nodes.meter_node import MeterNode
from bench.nodes.platform_node import PlatformNode
from bench.nodes.frf_codec import decode_frf
from bench.nodes.lines_codec import decode_lines
from bench.runs.programs import run_plan
from bench.runs.setup import Excitation, LabSetup, RunResult, RunSpec, StageTimes
from bench.transport.params import TransportParams
from bench.transport.protocol import CommandError, RunState

Progress = Callable[[int], None]


class RunIncomplete(RunFailed, RuntimeError):
    """A run that did not complete: the message names the node or stream and why."""


class RunAborted(RunIncomplete):
    """The controller stopped the run at an abort limit: ``controller: abort: <direction>, <band> ...``."""


class BenchClient(Protocol):
    """How :func:`execute_run` reaches a bench's nodes."""

    drives_source: bool
    """Whether :meth:`drive` streams the run (in process) or the source streams by itself (processes)."""
    stall_timeout_s: float
    """A run without estimator progress for this long fails [s]."""
    poll_s: float
    """Interval of the watch loop's liveliness check [s]."""
    status_every_s: float
    """Shortest interval of its ``run_status`` queries [s] (:func:`next_status_in`)."""
    status_max_every_s: float
    """Longest interval of its ``run_status`` queries [s]."""

    def call(self, node: str, command: str, payload: Mapping[str, Any], timeout_s: float, run_id: str) -> Any:
        """A command's result (CommandError naming the node, RunIncomplete if a node is lost meanwhile)."""
        ...

    def call_each(self, nodes: Sequence[str], command: str, payload: Mapping[str, Any], timeout_s: float,
                  run_id: str) -> dict[str, Any]:
        """:meth:`call` on each of ``nodes``, by node (at once where the nodes are processes)."""
        ...

    def check_alive(self, run_id: str) -> None:
        """RunIncomplete naming the first node that is gone."""
        ...

    def run_statuses(self) -> dict[str, dict[str, Any] | None]:
        """``cmd/run_status`` ``run`` of every node; None for a node that did not answer this round."""
        ...

    def drive(self, progress: Progress | None) -> None:
        """Let the source stream the armed run (returns at once where it streams by itself)."""
        ...

    def result_bytes(self, run_id: str, part: str = "spectrum") -> bytes:
        """The ``estimator/result`` block of the run (``part`` "frf": the broadband run's periodic FRF;
        RuntimeError/CommandError naming why not)."""
        ...

    def abort_all(self, run_id: str, reason: str) -> None:
        """``cmd/abort_run`` to every node still there (errors ignored)."""
        ...


def execute_run(client: BenchClient, setup: LabSetup, spec: RunSpec, progress: Progress | None = None,
                *, start_timeout_s: float = 30.0) -> RunResult:
    """Run ``spec`` on the bench behind ``client`` (module docstring); RunIncomplete if it fails."""
    setup, spec = run_plan(setup, spec)  # the broadband run has its schedule's (or controller's) length
    n_total = int(round(setup.duration_s * setup.fs_hz))
    run_id = f"{spec.name}-{uuid.uuid4().hex[:8]}"
    payload = setup_payload(run_id, setup, spec)
    replies: dict[str, Any] = {}
    try:
        # Every node but the source first, side by side: they only answer their inputs, which the source
        # begins once it is armed (the consumers-first order matters only against the source).
        *armed_first, source = START_ORDER
        try:
            client.check_alive(run_id)
            replies.update(client.call_each(armed_first, "start_run", payload, start_timeout_s, run_id))
            client.check_alive(run_id)
            replies[source] = client.call(source, "start_run", payload, start_timeout_s, run_id)
        except CommandError as exc:
            raise RunIncomplete(f"run {spec.name} not started: {exc}") from None
        client.drive(progress)
        status = watch(client, run_id, n_total, None if client.drives_source else progress)
        check_complete(status, spec, n_total, stream_rates(setup.cfg), setup.block_size)
        try:
            result_id, result = decode_result(client.result_bytes(run_id), setup.welch)
        except (RuntimeError, ValueError) as exc:
            raise RunIncomplete(f"run incomplete: no result from node estimator: {exc}") from None
        if result_id != run_id:
            raise RunIncomplete(f"run incomplete: node estimator sent the result of run {result_id!r}")
        if spec.excitation is Excitation.PERIODIC:
            try:
                frf_id, frf, _, _ = decode_frf(client.result_bytes(run_id, "frf"))
            except (RuntimeError, ValueError, CommandError) as exc:
                raise RunIncomplete(f"run incomplete: no FRF from node estimator: {exc}") from None
            if frf_id != run_id:
                raise RunIncomplete(f"run incomplete: node estimator sent the FRF of run {frf_id!r}")
            result = replace(result, frf=frf)
        if spec.excitation in (Excitation.MULTISINE, Excitation.CONTROLLED):
            try:
                lines_id, lines, _ = decode_lines(client.result_bytes(run_id, "lines"))
            except (RuntimeError, ValueError, CommandError) as exc:
                raise RunIncomplete(f"run incomplete: no line spectrum from node estimator: {exc}") from None
            if lines_id != run_id:
                raise RunIncomplete(f"run incomplete: node estimator sent the lines of run {lines_id!r}")
            result = replace(result, lines=lines)
    except BaseException as exc:
        client.abort_all(run_id, f"run aborted by the client: {exc}")
        raise
    crest = replies["controller"].get("crest_factor")
    times = StageTimes(excitation_platform=status["platform"]["stage_s"], meter=status["meter"]["stage_s"],
                       estimator=status["estimator"]["stage_s"], controller=status["controller"]["stage_s"])
    # stage_cpu_s is optional: a device in a node's place may not count CPU (0 then)
    cpu = StageTimes(**{k: status[n].get("stage_cpu_s", 0.0) for k, n in
                        (("excitation_platform", "platform"), ("meter", "meter"), ("estimator", "estimator"),
                         ("controller", "controller"))})
    ctl = status["controller"]
    control = None if ctl.get("accuracy") is None else {"schedule": ctl.get("schedule"), "accuracy": ctl["accuracy"]}
    return RunResult(spec, result, setup.duration_s, n_total, None if crest is None else np.asarray(crest), times,
                     control, cpu)


def next_status_in(samples: int, n_total: int, elapsed_s: float, every_s: float, max_every_s: float) -> float:
    """When to ask the nodes' ``run_status`` next [s from now]: after half the time the run has left at the
    estimator's rate so far (``samples`` of ``n_total`` in ``elapsed_s``), within [``every_s``, ``max_every_s``];
    ``every_s`` before any progress and once the estimator has every sample (the nodes finishing)."""
    if samples <= 0 or samples >= n_total or elapsed_s <= 0:
        return every_s
    left_s = (n_total - samples) * elapsed_s / samples
    return min(max(0.5 * left_s, every_s), max_every_s)


def watch(client: BenchClient, run_id: str, n_total: int, progress: Progress | None) -> dict[str, Any]:
    """Wait until every node reports the run done; RunIncomplete for an error, a lost node, a stall.

    Liveliness is checked every ``client.poll_s``; ``run_status`` is queried as :func:`next_status_in`
    says (often near the run's end, seldom in the middle of a long one)."""
    reported = 0
    t0 = time.monotonic()
    last_samples, t_progress, next_status = -1, t0, t0
    while True:
        client.check_alive(run_id)
        now = time.monotonic()
        if now < next_status:
            time.sleep(min(client.poll_s, next_status - now))
            continue
        runs = client.run_statuses()
        for name in NODE_NAMES:
            run = runs[name]
            if run is None:
                continue
            if run["run_id"] != run_id:
                raise RunIncomplete(f"run incomplete: node {name} lost run {run_id} (it now has "
                                    f"{run['run_id']}; restarted?)")
            if run["state"] in (RunState.ERROR, RunState.ABORTED):
                if str(run["error"]).startswith(ABORT_PREFIX):
                    raise RunAborted(run["error"])
                raise RunIncomplete(f"run incomplete: node {name}: {run['error']}")
        est = runs["estimator"]
        if est is not None:
            if progress is not None and est["samples"] > reported:
                progress(est["samples"] - reported)
                reported = est["samples"]
            if est["samples"] != last_samples:
                last_samples, t_progress = est["samples"], now
        if all(r is not None and r["state"] == RunState.DONE for r in runs.values()):
            return runs
        if now - t_progress >= client.stall_timeout_s:
            raise RunIncomplete(f"run incomplete: no progress for {client.stall_timeout_s:g} s; "
                                f"{behind(runs, n_total)}")
        next_status = now + next_status_in(max(last_samples, 0), n_total, now - t0, client.status_every_s,
                                           client.status_max_every_s)
        time.sleep(min(client.poll_s, next_status - now))


def behind(runs: Mapping[str, Any], n_total: int) -> str:
    """Which node and stream a stalled run waits for."""
    parts = []
    for name in NODE_NAMES:
        run = runs.get(name)
        if run is None:
            parts.append(f"node {name} does not answer")
        elif run["state"] != RunState.DONE:
            parts.append(f"node {name} {run['state']} at sample {run['samples']} of {n_total}")
    for name in NODE_NAMES:
        for path, c in ((runs.get(name) or {}).get("streams") or {}).items():
            if not c["last"]:
                parts.append(f"{path} delivered {c['samples']} samples to node {name}")
    return "; ".join(parts) or "all nodes done"


def check_complete(runs: Mapping[str, Any], spec: RunSpec, n_total: int, rates: StreamRates,
                   block_size: int) -> None:
    """RunIncomplete unless every stream the graph needs complete was published and received whole."""
    problems = []
    plat = runs["platform"]
    if plat["samples"] != n_total:
        problems.append(f"node platform streamed {plat['samples']} of {n_total} samples")
    for stream in GRAPH.required(spec.drive_on):
        n = rates.samples(stream, n_total)
        got = runs[stream.node].get("published", {}).get(stream.name)
        if got != n:
            problems.append(f"node {stream.node} published {got} of {n} samples on {stream.path}")
        for consumer in stream.consumers:
            c = (runs[consumer].get("streams") or {}).get(stream.path)
            if c is None or c["samples"] != n or not c["last"]:
                have = 0 if c is None else c["samples"]
                last = c is not None and c["last"]
                problems.append(f"node {consumer} received {have} of {n} samples on {stream.path}"
                                f"{'' if last else ' (no end-of-run block)'}")
    est = runs["estimator"]
    if est["samples"] != n_total:
        problems.append(f"node estimator processed {est['samples']} of {n_total} samples")
    if problems:
        raise RunIncomplete("run incomplete: " + "; ".join(problems))


class InProcessExecutor:
    """The bench in this process: the nodes' own code on a :class:`~bench.nodes.memory_bus.MemoryHub`.

    A run executor for :func:`bench.lab.reproduce.reproduce` (``executor(setup, spec, progress)``), and
    a bus for observers (:meth:`subscriber`, e.g. the Rerun bridge). Use as a context manager.

    Parameters
    ----------
    cfg : mapping
        The effective config; it fixes the stream rates, as a node process's ``--config`` does.
    """

    drives_source = True
    stall_timeout_s = 0.0  # nothing can progress once drive() has returned
    poll_s = status_every_s = status_max_every_s = 0.0

    def __init__(self, cfg: Mapping[str, Any]):
        self.cfg = cfg
        self.rates = stream_rates(cfg)
        self.hub = MemoryHub("inprocess", build(TransportParams, cfg["transport"], "transport"))
        self.bench = self.hub.bench
        self.nodes = {"controller": ControllerNode(self.hub.node("controller"), self.rates),
                      "platform": PlatformNode(self.hub.node("platform"), self.rates),
                      "meter": MeterNode(self.hub.node("meter"), self.rates),
                      "estimator": EstimatorNode(self.hub.node("estimator"), self.rates)}
        missing = set(GRAPH.node_names) - set(self.nodes)
        if missing:
            raise RuntimeError(f"in-process bench has no code for node(s) {', '.join(sorted(missing))}")
        for node in self.nodes.values():
            node.ready()

    def __enter__(self) -> InProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        for n in self.hub.nodes.values():
            n.close()

    def subscriber(self, node: str, stream: str, *, complete: bool = True, **kwargs: Any):
        """An observer's subscription to ``node/stream`` on the in-memory bus (every block: ``complete``
        is always true here)."""
        return self.hub.subscriber(node, stream, **kwargs)

    def __call__(self, setup: LabSetup, spec: RunSpec, progress: Progress | None = None) -> RunResult:
        return execute_run(self, setup, spec, progress)

    # -------------------------------------------------------------- BenchClient
    def call(self, node: str, command: str, payload: Mapping[str, Any], timeout_s: float, run_id: str) -> Any:
        return self.hub.call(node, command, payload)

    def call_each(self, nodes: Sequence[str], command: str, payload: Mapping[str, Any], timeout_s: float,
                  run_id: str) -> dict[str, Any]:
        return {node: self.hub.call(node, command, payload) for node in nodes}

    def check_alive(self, run_id: str) -> None:
        """In-process nodes cannot be lost."""

    def run_statuses(self) -> dict[str, dict[str, Any] | None]:
        return {name: self.hub.call(name, "run_status")["run"] for name in NODE_NAMES}

    def drive(self, progress: Progress | None) -> None:
        """Run the feedback loop on this thread: the controller's step (lead frames, then drive for what
        it observed), the platform's step (its outputs reach the meter, the estimator and, queued, the
        controller), until neither has anything left to do."""
        controller, platform = self.nodes["controller"], self.nodes["platform"]
        platform.on_progress = progress
        try:
            while True:
                moved = controller.serve_pending()
                if not platform.serve_pending() and not moved:
                    return
        finally:
            platform.on_progress = None

    def result_bytes(self, run_id: str, part: str = "spectrum") -> bytes:
        return self.hub.query("estimator", RESULT_STREAM, {"run_id": run_id, **({"part": part} if part != "spectrum" else {})})

    def abort_all(self, run_id: str, reason: str) -> None:
        for name in NODE_NAMES:
            try:
                self.hub.call(name, "abort_run", {"run_id": run_id, "reason": reason[:500]})
            except CommandError:
                pass


def run_in_process(setup: LabSetup, spec: RunSpec, progress: Progress | None = None) -> RunResult:
    """One run on a fresh in-process bench (for scripts and tests; a campaign reuses one bench)."""
    with InProcessExecutor(setup.cfg) as executor:
        return executor(setup, spec, progress)
