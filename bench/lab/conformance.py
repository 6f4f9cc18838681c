"""``bench conformance NODE --bench NAME``: check a running node against the bench's protocol.

The node may be the bench's own or a third party's (a device behind a node process of its own); it must
be part of a running bench, since a run needs every node of the graph. The checks:

* ``alive``: its liveliness token is visible;
* ``status``: its status reply is a JSON object of the documented schema, naming the node, listing the
  run commands;
* ``unknown_command``, ``bad_start_run``: an unknown command and a ``start_run`` with a bad field get
  error replies in the envelope, naming the cause;
* ``run``: one short run through the bench: the node's ``start_run`` and ``run_status`` replies match
  their schemas, the run completes (every stream the graph needs complete, whole), and every block the
  node publishes has the graph's channels and units, the bench's rate, the run's ``run_id``, consecutive
  ``seq`` and samples, and the end-of-run flag on its last block only;
* ``abort_run``: aborting the finished run replies ``{"aborted": false, ...}``;
* ``malformed_input``: a malformed block on each of its inputs is rejected and counted, and the node
  stays up.

Each check gives a line ``PASS name: detail`` or ``FAIL name: detail``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jsonschema

from bench.lab.executor import RunIncomplete, execute_run
from bench.lab.node_executor import NodeExecutor
from bench.nodes import schemas
from bench.nodes.common import setup_payload
from bench.nodes.graph import GRAPH, Rate, Stream
from bench.runs.setup import campaign_runs, lab_setup
from bench.transport import keys
from bench.transport.codec import Block
from bench.transport.node import get_status
from bench.transport.protocol import CommandError
from bench.transport.session import open_session

RUN_COMMANDS = ("start_run", "run_status", "abort_run", "shutdown")


@dataclass(frozen=True)
class Check:
    """One conformance check's outcome."""

    name: str
    ok: bool
    detail: str

    def __str__(self) -> str:
        return f"{'PASS' if self.ok else 'FAIL'} {self.name}: {self.detail}"


def _schema_errors(instance: Any, schema: Mapping[str, Any]) -> str | None:
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(instance), key=lambda e: list(e.path))
    if not errors:
        return None
    e = errors[0]
    return f"{'/'.join(map(str, e.path)) or '(top)'}: {e.message}"


class StreamAudit:
    """What one of the node's published streams delivered during the run, checked block by block."""

    def __init__(self, stream: Stream, fs_hz: float | None):
        self.stream = stream
        self.fs_hz = fs_hz
        self.problems: list[str] = []
        self.blocks = 0
        self.samples = 0
        self.last_seen = False
        self._next_seq = 0
        self._next_sample = 0
        self.run_id: str | None = None

    def on_block(self, block: Block) -> None:
        if self.run_id is None or block.meta.get("run_id") != self.run_id:
            return  # another run's block (or one before ours started)
        s = self.stream
        if tuple(block.channels) != s.channels or tuple(block.units) != s.units:
            self.problems.append(f"channels/units {block.channels}/{block.units}, the graph has {s.channels}/{s.units}")
        if self.fs_hz is not None and block.fs_hz != self.fs_hz:
            self.problems.append(f"fs {block.fs_hz} Hz, the bench runs at {self.fs_hz} Hz")
        if block.seq != self._next_seq or block.first_sample != self._next_sample:
            self.problems.append(f"block seq {block.seq} at sample {block.first_sample}, expected seq "
                                 f"{self._next_seq} at {self._next_sample}")
        if self.last_seen:
            self.problems.append(f"block seq {block.seq} after the end-of-run block")
        self._next_seq, self._next_sample = block.seq + 1, block.end_sample
        self.blocks += 1
        self.samples += block.n_samples
        self.last_seen = block.meta.get("last") is True


def run_checks(cfg: Mapping[str, Any], bench: str, node: str, duration_s: float | None = None,
               out: Callable[[str], object] = print) -> list[Check]:
    """Every check on ``node`` of the running ``bench`` (whose nodes run with ``cfg``); each result is
    passed to ``out`` as soon as it is known."""
    if node not in GRAPH.node_names:
        raise ValueError(f"no node {node!r} in the dataflow graph (nodes: {', '.join(GRAPH.node_names)})")
    checks: list[Check] = []

    def record(name: str, ok: bool, detail: str) -> None:
        checks.append(Check(name, ok, detail))
        out(str(checks[-1]))

    setup = lab_setup(cfg, duration_s)
    spec = next(r for r in campaign_runs(setup) if r.drive_on)  # drive on: every stream of the graph
    with NodeExecutor(cfg, bench, launch=False) as ex:
        session = ex.session
        record("alive", keys.alive(bench, node) in ex.watcher.alive(), f"liveliness token {keys.alive(bench, node)}")
        try:
            status = get_status(session, bench, node, timeout_s=ex.params.query_timeout_s)
            bad = _schema_errors(status, schemas.STATUS)
            missing = [c for c in RUN_COMMANDS if c not in status.get("commands", [])]
            ok = bad is None and status.get("node") == node and not missing
            record("status", ok, bad or (f"missing commands {missing}" if missing else f"state {status['state']!r}"))
        except CommandError as exc:
            record("status", False, str(exc))
        _error_reply(ex, node, "conformance_no_such_command", {}, "unknown command", "unknown_command", record)
        bad_payload = setup_payload("conformance-bad", setup, spec)
        bad_payload["spec"] = {**bad_payload["spec"], "kind": "no_such_kind"}
        _error_reply(ex, node, "start_run", bad_payload, "spec.kind", "bad_start_run", record)
        _run_check(ex, setup, spec, node, record)
        try:
            reply = ex.call(node, "abort_run", {"run_id": "conformance-finished"}, ex.params.query_timeout_s, "")
            bad = _schema_errors(reply, schemas.REPLIES["abort_run"])
            record("abort_run", bad is None and reply["aborted"] is False, bad or json.dumps(reply))
        except CommandError as exc:
            record("abort_run", False, str(exc))
        _malformed_inputs(ex, node, record)
    return checks


def _error_reply(ex: NodeExecutor, node: str, command: str, payload: Mapping[str, Any], cause: str, name: str,
                 record) -> None:
    try:
        reply = ex.call(node, command, payload, ex.params.query_timeout_s, "")
        record(name, False, f"{command} succeeded: {json.dumps(reply)[:200]}")
    except CommandError as exc:
        record(name, cause in str(exc), str(exc)[:300])


def _run_check(ex: NodeExecutor, setup, spec, node: str, record) -> None:
    audits = {s.path: StreamAudit(s, ex.rates.of(s)) for s in GRAPH.outputs(node, spec.drive_on)}
    # On the data path (every block, as the node's consumers get them), not the observers' best-effort copy.
    subs = [ex.subscriber(a.stream.node, a.stream.name, complete=True, on_block=a.on_block) for a in audits.values()]
    observed = _Observed(ex, node, audits)
    try:
        result = execute_run(observed, setup, spec, start_timeout_s=ex.params.start_run_timeout_s)
        status = ex.call(node, "run_status", {}, ex.params.query_timeout_s, "")
    except (RunIncomplete, CommandError) as exc:
        record("run", False, str(exc)[:400])
        return
    finally:
        _drain(audits, ex.params.query_timeout_s)
        for sub in subs:
            sub.close()
    replies = observed.replies
    problems = []
    for command, schema in (("start_run", schemas.REPLIES["start_run"]), ("run_status", schemas.REPLIES["run_status"])):
        bad = _schema_errors(replies.get(command, status if command == "run_status" else None), schema)
        if bad:
            problems.append(f"{command} reply: {bad}")
    for path, a in audits.items():
        n = ex.rates.samples(a.stream, result.n_samples)
        problems += [f"{path}: {p}" for p in a.problems[:3]]
        if a.stream.rate is not Rate.SPECTRUM and (a.samples != n or not a.last_seen):
            problems.append(f"{path}: {a.samples} of {n} samples seen{'' if a.last_seen else ', no end-of-run block'}")
    record("run", not problems, "; ".join(problems) or
           f"run {spec.name} complete; {', '.join(f'{p} {a.blocks} blocks' for p, a in audits.items())}")


class _Observed:
    """The executor as the run flow's client, noting the node's replies and the run's id on the way."""

    def __init__(self, ex: NodeExecutor, node: str, audits: Mapping[str, StreamAudit]):
        self._ex = ex
        self._node = node
        self._audits = audits
        self.replies: dict[str, Any] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._ex, name)

    def call(self, name: str, command: str, payload: Mapping[str, Any], timeout_s: float, run_id: str) -> Any:
        if command == "start_run":
            for a in self._audits.values():
                a.run_id = payload["run_id"]
        reply = self._ex.call(name, command, payload, timeout_s, run_id)
        if name == self._node:
            self.replies.setdefault(command, reply)
        return reply

    def call_each(self, names: Sequence[str], command: str, payload: Mapping[str, Any], timeout_s: float,
                  run_id: str) -> dict[str, Any]:
        if command == "start_run":
            for a in self._audits.values():
                a.run_id = payload["run_id"]
        replies = self._ex.call_each(names, command, payload, timeout_s, run_id)
        if self._node in replies:
            self.replies.setdefault(command, replies[self._node])
        return replies


def _drain(audits: Mapping[str, StreamAudit], timeout_s: float) -> None:
    """Wait for the observer copies of the last blocks (they may trail the run's end)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not all(a.last_seen for a in audits.values()):
        time.sleep(0.02)


def _malformed_inputs(ex: NodeExecutor, node: str, record) -> None:
    inputs = GRAPH.inputs(node)
    if not inputs:
        record("malformed_input", True, f"node {node} consumes no stream")
        return
    problems, refused = [], []
    # A router enforcing the launcher's identities drops a foreign session's put before any node sees it:
    # then there is no event to wait for, and the kit checks at once that nothing reached the node.
    enforced = _router_access_control(ex) == "identities"
    connect = [ex.data_endpoint] if ex.data_endpoint else None  # where the node's inputs come from
    with open_session(ex.params, ex.bench, mode="client", connect=connect) as session:
        for s in inputs:
            key = keys.stream(ex.bench, s.node, s.name)
            before = _counters(ex, node, key)
            pub = session.declare_publisher(key)
            try:
                deadline = time.monotonic() + ex.params.ready_timeout_s
                while not pub.matching_status.matching and time.monotonic() < deadline:
                    time.sleep(ex.params.match_poll_s)
                pub.put(b"JUNK" + bytes(60))
                while (not enforced and _counters(ex, node, key)[1] <= before[1]
                       and time.monotonic() < deadline):
                    time.sleep(ex.params.match_poll_s)
            finally:
                pub.undeclare()
            received, rejected = _counters(ex, node, key)
            if rejected > before[1]:
                continue
            if received == before[0]:  # never reached the node: the bench's access control dropped it
                refused.append(key)
            elif enforced:
                problems.append(f"a malformed block on {key} passed the router, which declares it enforces "
                                "identities")
            else:
                problems.append(f"a malformed block on {key} reached the node but was not counted as rejected")
    if keys.alive(ex.bench, node) not in ex.watcher.alive():
        problems.append(f"node {node} is gone after the malformed blocks")
    detail = f"rejected and counted on {', '.join(s.path for s in inputs if keys.stream(ex.bench, s.node, s.name) not in refused) or 'none'}"
    if refused:
        detail += (f"; refused by the bench's access control before the node"
                   f"{' (the router enforces identities)' if enforced else ''}: {', '.join(refused)}")
    record("malformed_input", not problems, "; ".join(problems) or detail + "; node still up")


def _router_access_control(ex: NodeExecutor) -> str:
    """What the bench's router says it enforces (``"identities"``, ``"config"``, ``"none"``; ``"unknown"``
    from a router that does not say, e.g. a third party's)."""
    try:
        status = get_status(ex.session, ex.bench, keys.ROUTER_NODE, timeout_s=ex.params.query_timeout_s)
    except CommandError:
        return "unknown"
    return str(status.get("access_control", "unknown"))


def _counters(ex: NodeExecutor, node: str, key: str) -> tuple[int, int]:
    """(received, rejected) blocks of ``node``'s subscriber on ``key``."""
    sub = get_status(ex.session, ex.bench, node, timeout_s=ex.params.query_timeout_s).get("subscribers", {}).get(key, {})
    return int(sub.get("received", 0)), int(sub.get("rejected_total", 0))
