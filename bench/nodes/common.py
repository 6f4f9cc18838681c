"""What the three node processes share: stream layouts, the ``start_run`` request, run state, commands.

A run is started by a client (``bench.lab.node_executor.NodeExecutor``) with ``cmd/start_run`` on each node,
estimator first, then meter, then platform (the source). The request is one JSON object::

    {"run_id": "table2_1-3f2a9c01",          # any short string; every block of the run carries it
     "config_toml": "...",                   # the effective config as TOML (bench.config.dumps)
     "spec": {"name": ..., "kind": ..., ...},  # a RunSpec, arrays as lists (spec_to_json)
     "duration_s": 2.5, "block_size": 2400}

Each node rebuilds the library objects from it exactly as ``bench.runs.setup.run_in_process`` does, so the
numbers through the nodes equal the in-process ones bit for bit. Every node answers ``cmd/run_status``
(state ``idle|armed|running|done|error|aborted``, counters, stage time) and ``cmd/abort_run``; a new
``start_run`` supersedes (aborts) the node's previous run. Blocks of another run (other ``run_id``, or
none) are ignored and counted (``ignored_blocks`` in the status), never mixed into the current run.

Stream rates are fixed per node process (its ``--config``): the subscribers validate the sample rate of
every block, so a run whose ``experiments.fs_hz`` or ``meter.demodulator.output_decimation`` differs from
the node's is refused with an error naming both values.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.runs.setup import RUN_KINDS, LabSetup, RunSpec, lab_setup
from bench.config import ConfigError, default_config, merge
from bench.runs.stages import ESTIMATOR_CHANNELS
from bench.transport.node import Node
from meter.modal import CASING_AXES

log = logging.getLogger(__name__)

NODE_NAMES: tuple[str, ...] = ("platform", "meter", "estimator")
"""The bench's node processes, in the order a run is started downstream-first: see :data:`START_ORDER`."""
START_ORDER: tuple[str, ...] = ("estimator", "meter", "platform")
"""Consumers are armed before the source starts streaming."""

RUN_ID_MAX_LEN = 100
"""Longest accepted ``run_id`` [characters] (it goes into every block header)."""

CASING_UNITS: tuple[str, ...] = ("m/s^2", "m/s^2", "m/s^2", "rad/s^2", "rad/s^2", "rad/s^2")
LEG_CHANNELS: tuple[str, ...] = tuple(f"leg{k}" for k in range(1, 7))


@dataclass(frozen=True)
class StreamLayout:
    """One stream of the bench: key ``cmfm/<bench>/<node>/<name>``, channels, units, rate.

    ``rate_divisor`` is 1 for full-rate streams; the Delta-phi stream runs at ``fs / output_decimation``
    (:func:`stream_fs`).
    """

    node: str
    name: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    decimated: bool = False

    @property
    def path(self) -> str:
        """``<node>/<name>``, as used in messages and status."""
        return f"{self.node}/{self.name}"


PLATFORM_CASING = StreamLayout("platform", "casing", CASING_AXES, CASING_UNITS)
"""a0 at the meter origin, physical (the meter's input)."""
PLATFORM_ACCELEROMETERS = StreamLayout("platform", "accelerometers", LEG_CHANNELS, ("m/s^2",) * 6)
"""The six leg accelerometers as the DAQ reads them (leg-axial, noisy, quantised)."""
METER_SENSORS = StreamLayout("meter", "sensors", ("s1", "s2"), ("m", "m"))
METER_CASING_ACCELEROMETERS = StreamLayout("meter", "casing_accelerometers", CASING_AXES, CASING_UNITS)
"""Casing accelerations at the meter origin as measured on the casing: physical a0 + sensor noise."""
METER_DRIVE = StreamLayout("meter", "drive", ("drive_moment", "drive_frequency"), ("N m", "Hz"))
METER_PHASE = StreamLayout("meter", "phase", ("delta_phi", "flow"), ("rad", "kg/s"), decimated=True)
"""Delta-phi and the flow it means, at fs / output_decimation; sample k is at input sample k * decimation."""

PSD_CHANNELS: tuple[str, ...] = tuple(f"psd_{c}" for c in ESTIMATOR_CHANNELS)
PSD_UNITS: tuple[str, ...] = ("(m/s^2)^2/Hz",) * 3 + ("(rad/s^2)^2/Hz",) * 3 + ("m^2/Hz",) * 2
ESTIMATOR_PSD = StreamLayout("estimator", "psd", PSD_CHANNELS, PSD_UNITS)
"""Partial Welch PSDs (the diagonal of the cross-spectral matrix); the sample axis is frequency."""

INPUTS_OF: dict[str, str] = {PLATFORM_CASING.path: "meter", PLATFORM_ACCELEROMETERS.path: "estimator",
                             METER_SENSORS.path: "estimator", METER_DRIVE.path: "estimator",
                             METER_PHASE.path: "estimator"}
"""Which node subscribes to each input stream."""


@dataclass(frozen=True)
class StreamRates:
    """The fixed rates of a node process's streams (from its ``--config``)."""

    fs_hz: float
    output_decimation: int

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> StreamRates:
        fs = float(cfg["experiments"]["fs_hz"])
        d = cfg["meter"]["demodulator"]["output_decimation"]
        if not (math.isfinite(fs) and fs > 0):
            raise ConfigError(f"experiments.fs_hz must be positive, got {fs}")
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            raise ConfigError(f"meter.demodulator.output_decimation must be an integer >= 1, got {d!r}")
        return cls(fs, d)

    def of(self, layout: StreamLayout) -> float:
        """Sample rate of ``layout`` [Hz]."""
        return self.fs_hz / self.output_decimation if layout.decimated else self.fs_hz


# ----------------------------------------------------------------------------------- run spec <-> JSON
def _array_json(a: np.ndarray | None) -> list[float] | None:
    return None if a is None else [float(v) for v in np.asarray(a, dtype=float)]


def spec_to_json(spec: RunSpec) -> dict[str, Any]:
    """A :class:`RunSpec` as JSON-able values (arrays as lists; floats round-trip exactly)."""
    return {"name": spec.name, "kind": spec.kind, "drive_on": bool(spec.drive_on), "excitation": spec.excitation,
            "force_rms": _array_json(spec.force_rms), "casing_rms": _array_json(spec.casing_rms),
            "seed": int(spec.seed), "experiment": spec.experiment}


SPEC_FIELDS = ("name", "kind", "drive_on", "excitation", "force_rms", "casing_rms", "seed", "experiment")


def _six_or_none(name: str, value: Any) -> np.ndarray | None:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 6 or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise ValueError(f"spec.{name} must be null or a list of 6 numbers, got {value!r}")
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"spec.{name} must hold finite non-negative numbers, got {value!r}")
    return arr


def spec_from_json(d: Any) -> RunSpec:
    """Parse and validate a run spec sent by :func:`spec_to_json` (ValueError naming the bad field)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"spec must be a JSON object, got {type(d).__name__}")
    unknown = sorted(set(d) - set(SPEC_FIELDS))
    if unknown:
        raise ValueError(f"unknown spec field {unknown[0]!r} (known: {', '.join(SPEC_FIELDS)})")
    missing = [k for k in SPEC_FIELDS if k not in d and k != "experiment"]
    if missing:
        raise ValueError(f"spec has no field {missing[0]!r}")
    if not isinstance(d["name"], str) or not d["name"]:
        raise ValueError(f"spec.name must be a non-empty string, got {d['name']!r}")
    if d["kind"] not in RUN_KINDS:
        raise ValueError(f"spec.kind must be one of {', '.join(RUN_KINDS)}, got {d['kind']!r}")
    if not isinstance(d["drive_on"], bool):
        raise ValueError(f"spec.drive_on must be true or false, got {d['drive_on']!r}")
    if d["excitation"] not in ("random", "multisine"):
        raise ValueError(f"spec.excitation must be 'random' or 'multisine', got {d['excitation']!r}")
    force, casing = _six_or_none("force_rms", d["force_rms"]), _six_or_none("casing_rms", d["casing_rms"])
    if d["excitation"] == "random" and force is None:
        raise ValueError("spec.force_rms is needed for a random excitation")
    if d["excitation"] == "multisine" and casing is None:
        raise ValueError("spec.casing_rms is needed for a multi-sine excitation")
    seed = d["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"spec.seed must be an integer >= 0, got {seed!r}")
    exp = d.get("experiment")
    if exp is not None and (isinstance(exp, bool) or not isinstance(exp, int)):
        raise ValueError(f"spec.experiment must be null or an integer, got {exp!r}")
    return RunSpec(d["name"], d["kind"], d["drive_on"], d["excitation"], force, casing, seed, exp)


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
        """Samples of the run per full-rate stream (as ``run_in_process`` counts them)."""
        return int(round(self.setup.duration_s * self.setup.fs_hz))


def start_run_payload(run_id: str, config_toml: str, spec: RunSpec, duration_s: float, block_size: int) -> dict:
    """The JSON object of ``cmd/start_run`` (module docstring)."""
    return {"run_id": run_id, "config_toml": config_toml, "spec": spec_to_json(spec),
            "duration_s": float(duration_s), "block_size": int(block_size)}


START_FIELDS = ("run_id", "config_toml", "spec", "duration_s", "block_size")


def parse_run_request(payload: Mapping[str, Any], rates: StreamRates) -> RunRequest:
    """Validate a ``start_run`` payload and build the run's setup.

    Raises
    ------
    ValueError
        (or :class:`bench.config.ConfigError`) naming the bad field, config key or value: unknown or
        missing fields, invalid TOML, unknown config keys, a non-positive duration, frequencies above
        Nyquist, a bad spec, or stream rates that differ from this node's.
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
    try:
        tree = tomllib.loads(payload["config_toml"])
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config_toml is not valid TOML: {exc}") from None
    cfg = merge(default_config(), tree)
    duration, block = payload["duration_s"], payload["block_size"]
    if isinstance(duration, bool) or not isinstance(duration, int | float):
        raise ValueError(f"duration_s must be a number, got {duration!r}")
    if isinstance(block, bool) or not isinstance(block, int):
        raise ValueError(f"block_size must be an integer, got {block!r}")
    setup = lab_setup(cfg, float(duration), block)  # ConfigError for negative duration, Nyquist, ...
    run_rates = StreamRates.from_config(cfg)
    if run_rates != rates:
        raise ValueError(f"the run's stream rates (experiments.fs_hz = {run_rates.fs_hz}, "
                         f"meter.demodulator.output_decimation = {run_rates.output_decimation}) differ from "
                         f"this node's ({rates.fs_hz}, {rates.output_decimation}); restart the node with the "
                         f"run's --config")
    return RunRequest(run_id, cfg, setup, spec_from_json(payload["spec"]))


# ----------------------------------------------------------------------------------- run state
IDLE, ARMED, RUNNING, DONE, ERROR, ABORTED = "idle", "armed", "running", "done", "error", "aborted"


@dataclass
class RunState:
    """One run as a node sees it (reported by ``cmd/run_status``)."""

    request: RunRequest
    state: str = ARMED
    error: str | None = None
    samples: int = 0
    """Full-rate samples processed so far."""
    stage_s: float = 0.0
    """Wall time spent in this node's library objects [s] (the in-process ``StageTimes`` counterpart)."""
    t_armed: float = field(default_factory=time.monotonic)
    t_start: float | None = None
    t_end: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def run_id(self) -> str:
        return self.request.run_id

    @property
    def active(self) -> bool:
        return self.state in (ARMED, RUNNING)

    def begin(self) -> None:
        if self.state == ARMED:
            self.state = RUNNING
            self.t_start = time.monotonic()

    def finish(self, state: str, error: str | None = None) -> bool:
        """End the run as ``done``, ``error`` or ``aborted``; the first end wins (returns whether this was it)."""
        if not self.active:
            return False
        self.state = state
        self.error = error
        self.t_end = time.monotonic()
        if error:
            (log.warning if state == ABORTED else log.error)("run %s %s: %s", self.run_id, state, error)
        return True

    def as_dict(self) -> dict[str, Any]:
        t0 = self.t_start
        wall = None if t0 is None else (self.t_end or time.monotonic()) - t0
        return {"run_id": self.run_id, "spec": self.request.spec.name, "state": self.state, "error": self.error,
                "n_total": self.request.n_total, "samples": self.samples, "stage_s": self.stage_s,
                "wall_s": wall, **self.extra}


class RunNode:
    """The run protocol of one node: ``start_run``, ``abort_run``, ``run_status`` and status fields.

    Subclasses implement :meth:`arm` (build the run's objects, return the reply fields) and may override
    :meth:`on_abort`. ``lock`` guards the current run; block handlers hold it while they process.
    """

    name = ""

    def __init__(self, node: Node, rates: StreamRates):
        self.node = node
        self.rates = rates
        self.lock = threading.RLock()
        self.run: RunState | None = None
        self.ignored_blocks = 0
        self.runs = {DONE: 0, ERROR: 0, ABORTED: 0}
        node.add_command("start_run", self._cmd_start_run)
        node.add_command("abort_run", self._cmd_abort_run)
        node.add_command("run_status", lambda payload: self.run_status())

    def ready(self) -> None:
        """Install the status fields and report ``idle``: from now on the node takes runs. Called last
        by ``serve`` (the liveliness token appears earlier, when the session opens)."""
        self.node.status_fn = self.status_fields
        self.node.set_state(IDLE)

    # -------------------------------------------------------------- hooks
    def arm(self, req: RunRequest) -> tuple[RunState, dict[str, Any]]:
        raise NotImplementedError

    def on_abort(self, run: RunState) -> None:
        """Called with the lock held when ``run`` is aborted or superseded."""

    # -------------------------------------------------------------- commands
    def _cmd_start_run(self, payload: dict[str, Any]) -> dict[str, Any]:
        req = parse_run_request(payload, self.rates)
        with self.lock:
            if self.run is not None and self.run.active:
                self.abort(f"superseded by run {req.run_id}")
            run, reply = self.arm(req)
            self.run = run
            self.node.set_state(f"{ARMED} {req.run_id}")
        log.info("%s: armed run %s (%s, %d samples)", self.name, req.run_id, req.spec.name, req.n_total)
        return {"run_id": req.run_id, "state": ARMED, "n_total": req.n_total, **reply}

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
            if run is not None and run.finish(ABORTED, reason):
                self.on_abort(run)
                self.ended(run)

    def ended(self, run: RunState) -> None:
        """Bookkeeping once ``run`` has left the active states."""
        self.runs[run.state] = self.runs.get(run.state, 0) + 1
        self.node.set_state(f"{run.state} {run.run_id}")

    def fail(self, run: RunState, error: str) -> None:
        """End ``run`` with an error (if still active)."""
        with self.lock:
            if run.finish(ERROR, error):
                self.on_abort(run)
                self.ended(run)

    def complete(self, run: RunState) -> None:
        """End ``run`` as done (if still active)."""
        with self.lock:
            if run.finish(DONE):
                self.ended(run)

    def current(self, block_meta: Mapping[str, Any]) -> RunState | None:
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
                "runs": dict(self.runs), "fs_hz": self.rates.fs_hz,
                "output_decimation": self.rates.output_decimation}


def configure_logging(node: str) -> None:
    """Log lines of a node process: time, node, level, message (to stderr, i.e. the launcher's log file)."""
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {node} %(name)s %(levelname)s %(message)s")
