"""What the node processes share: the ``start_run`` request, the run record, the run protocol.

A run is started by a client (:mod:`bench.lab.executor`) with ``cmd/start_run`` on each node in the
graph's start order (consumers first, the source last). The request is one JSON object::

    {"run_id": "table2_1-3f2a9c01",          # any short string; every block of the run carries it
     "config_toml": "...",                   # the effective config as TOML (bench.config.dumps)
     "spec": {"name": ..., "kind": ..., ...},  # a RunSpec (bench.runs.setup), arrays as lists
     "duration_s": 2.5, "block_size": 24000}

Each node rebuilds the library objects from it, so every node (and the in-process run, which runs the
same node code on the in-memory bus) computes with exactly the same objects. Every node answers
``cmd/run_status`` (state: :class:`bench.transport.protocol.RunState`, counters, stage time) and
``cmd/abort_run``; a new ``start_run`` supersedes (aborts) the node's previous run. Blocks of another
run (other ``run_id``, or none) are ignored and counted (``ignored_blocks`` in the status), never mixed
into the current run.

Stream rates are fixed per node process (its ``--config``): the subscribers validate the sample rate of
every block, so a run whose ``experiments.fs_hz`` or ``meter.demodulator.output_decimation`` differs from
the node's is refused with an error naming both values.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
import tomllib
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

from bench.config import ConfigError, default_config, dumps, merge
from bench.nodes.graph import GRAPH, Stream, StreamRates, monitor_decimation
from bench.runs.setup import LabSetup, RunSpec, lab_setup
from bench.transport.params import TransportParams
from bench.transport.protocol import RunState, from_json, to_json

log = logging.getLogger(__name__)

NODE_NAMES: tuple[str, ...] = GRAPH.node_names
"""The bench's node processes."""
START_ORDER: tuple[str, ...] = GRAPH.start_order()
"""Consumers are armed before the source starts streaming."""

RUN_ID_MAX_LEN = 100
"""Longest accepted ``run_id`` [characters] (it goes into every block header)."""


def stream_rates(cfg: Mapping[str, Any]) -> StreamRates:
    """The stream rates of a config (ConfigError naming the key when invalid)."""
    try:
        return StreamRates(float(cfg["experiments"]["fs_hz"]), cfg["meter"]["demodulator"]["output_decimation"])
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


# ----------------------------------------------------------------------------------- start_run request
@dataclass(frozen=True)
class RunRequest:
    """A validated ``start_run``: the run's id, config, setup and spec."""

    run_id: str
    cfg: dict[str, Any]
    setup: LabSetup
    spec: RunSpec

    @property
    def n_total(self) -> int:
        """Samples of the run per full-rate stream (``round(duration_s * fs_hz)``)."""
        return int(round(self.setup.duration_s * self.setup.fs_hz))


def start_run_payload(run_id: str, config_toml: str, spec: RunSpec, duration_s: float, block_size: int) -> dict:
    """The JSON object of ``cmd/start_run`` (module docstring)."""
    return {"run_id": run_id, "config_toml": config_toml, "spec": to_json(spec),
            "duration_s": float(duration_s), "block_size": int(block_size)}


def setup_payload(run_id: str, setup: LabSetup, spec: RunSpec) -> dict:
    """:func:`start_run_payload` for a run of ``setup``."""
    return start_run_payload(run_id, dumps(setup.cfg), spec, setup.duration_s, setup.block_size)


START_FIELDS = ("run_id", "config_toml", "spec", "duration_s", "block_size")


@functools.lru_cache(maxsize=4)
def _run_setup(config_toml: str, duration_s: float, block_size: int) -> tuple[Mapping[str, Any], LabSetup]:
    """The config tree and the validated setup of a run (ConfigError naming what is wrong).

    Cached: a campaign's runs share one config, and building the setup (the models, the excitation
    plans) took ~25 ms of each node's CPU per run, with the other nodes waiting. The in-process path
    builds it once per campaign as well; :class:`~bench.runs.setup.LabSetup` is frozen."""
    try:
        tree = tomllib.loads(config_toml)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config_toml is not valid TOML: {exc}") from None
    cfg = merge(default_config(), tree)
    return cfg, lab_setup(cfg, duration_s, block_size)  # ConfigError for negative duration, Nyquist, ...


def parse_run_request(payload: Mapping[str, Any], rates: StreamRates,
                      max_run_s: float = TransportParams.max_run_s) -> RunRequest:
    """Validate a ``start_run`` payload and build the run's setup.

    Raises
    ------
    ValueError
        (or :class:`bench.config.ConfigError`) naming the bad field, config key or value: unknown or
        missing fields, invalid TOML, unknown config keys, a non-positive duration, frequencies above
        Nyquist, a bad spec, a run longer than ``max_run_s`` [s], or stream rates that differ from this
        node's.
    """
    unknown = sorted(set(payload) - set(START_FIELDS))
    if unknown:
        raise ValueError(f"unknown start_run field {unknown[0]!r} (known: {', '.join(START_FIELDS)})")
    missing = [k for k in START_FIELDS if k not in payload]
    if missing:
        raise ValueError(f"start_run has no field {missing[0]!r}")
    run_id = payload["run_id"]
    if not isinstance(run_id, str) or not run_id or len(run_id) > RUN_ID_MAX_LEN:
        raise ValueError(f"run_id must be a string of 1..{RUN_ID_MAX_LEN} characters, got {run_id!r}")
    if not isinstance(payload["config_toml"], str):
        raise ValueError("config_toml must be a string of TOML")
    duration, block = payload["duration_s"], payload["block_size"]
    if isinstance(duration, bool) or not isinstance(duration, int | float):
        raise ValueError(f"duration_s must be a number, got {duration!r}")
    if isinstance(block, bool) or not isinstance(block, int):
        raise ValueError(f"block_size must be an integer, got {block!r}")
    if duration > max_run_s:
        raise ValueError(f"duration_s = {duration} s is longer than this node accepts ({max_run_s} s, "
                         f"[transport] max_run_s)")
    cfg, setup = _run_setup(payload["config_toml"], float(duration), block)
    run_rates = stream_rates(cfg)
    if run_rates != rates:
        raise ValueError(f"the run's stream rates (experiments.fs_hz = {run_rates.fs_hz}, "
                         f"meter.demodulator.output_decimation = {run_rates.output_decimation}) differ from "
                         f"this node's ({rates.fs_hz}, {rates.output_decimation}); restart the node with the "
                         f"run's --config")
    return RunRequest(run_id, cfg, setup, from_json(RunSpec, payload["spec"], "spec"))


# ----------------------------------------------------------------------------------- run record
@dataclass
class RunRecord:
    """One run as a node sees it (reported by ``cmd/run_status``)."""

    request: RunRequest
    state: RunState = RunState.ARMED
    error: str | None = None
    samples: int = 0
    """Full-rate samples processed so far."""
    stage_s: float = 0.0
    """Wall time spent in this node's library objects [s] (the in-process ``StageTimes`` counterpart)."""
    stage_cpu_s: float = 0.0
    """CPU time of the calling thread in them [s] (``time.thread_time``: the same work costs more CPU in a
    node process than in one process, ``benchmarks/bench_nodes.py``)."""
    t_armed: float = field(default_factory=time.monotonic)
    t_start: float | None = None
    t_end: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def run_id(self) -> str:
        return self.request.run_id

    @property
    def active(self) -> bool:
        return self.state.active

    @contextmanager
    def stage(self) -> Iterator[None]:
        """Count the wall and thread CPU time of the block inside in :attr:`stage_s`, :attr:`stage_cpu_s`."""
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            yield
        finally:
            self.stage_s += time.perf_counter() - t0
            self.stage_cpu_s += time.thread_time() - c0

    def begin(self) -> None:
        if self.state is RunState.ARMED:
            self.state = RunState.RUNNING
            self.t_start = time.monotonic()

    def finish(self, state: RunState, error: str | None = None) -> bool:
        """End the run as ``done``, ``error`` or ``aborted``; the first end wins (returns whether this was it)."""
        if not self.active:
            return False
        self.state = state
        self.error = error
        self.t_end = time.monotonic()
        if error:
            (log.warning if state is RunState.ABORTED else log.error)("run %s %s: %s", self.run_id, state, error)
        return True

    def as_dict(self) -> dict[str, Any]:
        t0 = self.t_start
        wall = None if t0 is None else (self.t_end or time.monotonic()) - t0
        return {"run_id": self.run_id, "spec": self.request.spec.name, "state": self.state.value, "error": self.error,
                "n_total": self.request.n_total, "samples": self.samples, "stage_s": self.stage_s,
                "stage_cpu_s": self.stage_cpu_s, "wall_s": wall, **self.extra}


class Bus(Protocol):
    """What a node's code uses of its transport: a :class:`bench.transport.node.Node` on Zenoh, or a
    :class:`bench.nodes.memory_bus.MemoryNode` in process."""

    bench: str
    name: str
    params: TransportParams
    status_fn: Any

    def publisher(self, stream: str, channels, units, fs_hz: float, **kwargs: Any) -> Any: ...
    def subscriber(self, node: str, stream: str, **kwargs: Any) -> Any: ...
    def add_command(self, name: str, handler: Any) -> None: ...
    def add_queryable(self, stream: str, handler: Any) -> None: ...
    def set_state(self, state: str) -> None: ...
    def flush(self) -> bool: ...


class RunNode:
    """The run protocol of one node: ``start_run``, ``abort_run``, ``run_status`` and status fields.

    Subclasses implement :meth:`arm` (build the run's objects, return the reply fields) and may override
    :meth:`on_abort`. ``lock`` guards the current run; block handlers hold it while they process.
    """

    name = ""

    def __init__(self, node: Bus, rates: StreamRates):
        self.node = node
        self.rates = rates
        self.lock = threading.RLock()
        self.run: RunRecord | None = None
        self.ignored_blocks = 0
        self.runs = {RunState.DONE: 0, RunState.ERROR: 0, RunState.ABORTED: 0}
        node.add_command("start_run", self._cmd_start_run)
        node.add_command("abort_run", self._cmd_abort_run)
        node.add_command("run_status", lambda payload: self.run_status())

    def ready(self) -> None:
        """Install the status fields and report ``idle``: from now on the node takes runs. Called last
        by ``serve`` (the liveliness token appears earlier, when the session opens)."""
        self.node.status_fn = self.status_fields
        self.node.set_state(RunState.IDLE.value)

    def publishers(self, req: RunRequest, extra_meta: Mapping[str, Mapping[str, Any]] | None = None
                   ) -> dict[str, Any]:
        """A publisher for each stream the graph gives this node in ``req``'s run, by stream name; every
        block carries the run's id (and ``extra_meta[stream]``, if given) in its header."""
        extra_meta = extra_meta or {}
        return {s.name: self.node.publisher(s.name, s.channels, s.units, self.stream_fs(s, req),
                                            meta={"run_id": req.run_id, **extra_meta.get(s.name, {})},
                                            monitor_decimation=monitor_decimation(s, self.node.params.monitor_decimation))
                for s in GRAPH.outputs(self.name, req.spec.drive_on)}

    def stream_fs(self, stream: Stream, req: RunRequest) -> float:
        """Sample rate of ``stream`` in ``req``'s run [Hz] (a spectrum's: bins per Hz)."""
        fs = self.rates.of(stream)
        return req.setup.welch.nfft / req.setup.fs_hz if fs is None else fs

    # -------------------------------------------------------------- hooks
    def arm(self, req: RunRequest) -> tuple[RunRecord, dict[str, Any]]:
        raise NotImplementedError

    def on_abort(self, run: RunRecord) -> None:
        """Called with the lock held when ``run`` is aborted or superseded."""

    # -------------------------------------------------------------- commands
    def _cmd_start_run(self, payload: dict[str, Any]) -> dict[str, Any]:
        req = parse_run_request(payload, self.rates, self.node.params.max_run_s)
        with self.lock:
            if self.run is not None and self.run.active:
                self.abort(f"superseded by run {req.run_id}")
            run, reply = self.arm(req)
            self.run = run
            self.node.set_state(f"{RunState.ARMED.value} {req.run_id}")
        log.info("%s: armed run %s (%s, %d samples)", self.name, req.run_id, req.spec.name, req.n_total)
        return {"run_id": req.run_id, "state": RunState.ARMED.value, "n_total": req.n_total, **reply}

    def _cmd_abort_run(self, payload: dict[str, Any]) -> dict[str, Any]:
        reason = str(payload.get("reason", "cmd/abort_run"))
        run_id = payload.get("run_id")
        with self.lock:
            run = self.run
            if run is None or (run_id is not None and run.run_id != run_id):
                return {"aborted": False, "run_id": None if run is None else run.run_id}
            was_active = run.active
            self.abort(reason)
        return {"aborted": was_active, "run_id": run.run_id}

    def abort(self, reason: str) -> None:
        """Abort the current run (lock held by the caller or taken here)."""
        with self.lock:
            run = self.run
            if run is not None and run.finish(RunState.ABORTED, reason):
                self.on_abort(run)
                self.ended(run)

    def ended(self, run: RunRecord) -> None:
        """Bookkeeping once ``run`` has left the active states."""
        self.runs[run.state] = self.runs.get(run.state, 0) + 1
        self.node.set_state(f"{run.state.value} {run.run_id}")

    def fail(self, run: RunRecord, error: str) -> None:
        """End ``run`` with an error (if still active)."""
        with self.lock:
            if run.finish(RunState.ERROR, error):
                self.on_abort(run)
                self.ended(run)

    def complete(self, run: RunRecord) -> None:
        """End ``run`` as done (if still active)."""
        with self.lock:
            if run.finish(RunState.DONE):
                self.ended(run)

    def belongs(self, block: Any) -> bool:
        """The ``accept`` predicate of the node's subscribers: whether ``block`` is of the active run.

        Checked before the stream's order check (:class:`bench.transport.streams.BlockReceiver`), so a
        block of another run (or with a forged ``run_id``) is counted here as ignored and never advances
        the tracker of the run's stream: the real next block is still accepted.
        """
        run = self.run
        if run is None or not run.active or block.meta.get("run_id") != run.run_id:
            self.ignored_blocks += 1
            return False
        return True

    def current(self, block_meta: Mapping[str, Any]) -> RunRecord | None:
        """The active run a block belongs to, or None (then the block is counted as ignored)."""
        run = self.run
        if run is None or not run.active or block_meta.get("run_id") != run.run_id:
            self.ignored_blocks += 1
            return None
        return run

    def run_status(self) -> dict[str, Any]:
        run = self.run
        return {"node": self.name, "run": None if run is None else run.as_dict()}

    def status_fields(self) -> dict[str, Any]:
        """Extra fields of the node's ``status`` reply."""
        run = self.run
        return {"run": None if run is None else run.as_dict(), "ignored_blocks": self.ignored_blocks,
                "runs": {k.value: v for k, v in self.runs.items()}, "fs_hz": self.rates.fs_hz,
                "output_decimation": self.rates.output_decimation}


def configure_logging(node: str) -> None:
    """Log lines of a node process: time, node, level, message (to stderr, i.e. the launcher's log file)."""
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {node} %(name)s %(levelname)s %(message)s")
