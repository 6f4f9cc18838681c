"""The in-memory bus: the bench's nodes in one process, with the same messages as on Zenoh.

A :class:`MemoryHub` stands in for the router; each :class:`MemoryNode` stands in for one node's
:class:`bench.transport.node.Node` and offers what the node code uses of it (publishers, subscribers,
commands, byte queryables, state, flush). Publishers encode every block exactly as on the wire
(:class:`bench.transport.streams.BlockPublisher`) and the hub hands the bytes at once, on the caller's
thread, to every subscriber of the key, which decodes and checks them as a zenoh subscriber does
(:class:`bench.transport.streams.BlockReceiver`). Commands go through the same JSON payload and reply
envelope (:mod:`bench.transport.protocol`). So an in-process run executes the nodes' own code on the
same bytes: only the bus differs, and the numbers are bit-identical to a run through the processes.

Delivery is synchronous and depth-first: a platform block reaches the meter, whose outputs reach the
estimator, before the platform's ``put`` returns; nothing is queued, so memory stays bounded.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from bench.transport import keys
from bench.transport.params import TransportParams
from bench.transport.protocol import CommandError, decode_reply, encode_reply, json_default
from bench.transport.streams import BlockPublisher, BlockReceiver

CommandHandler = Callable[[dict[str, Any]], Any]
BytesHandler = Callable[[dict[str, Any]], bytes]


def memory_producer(node: str) -> str:
    """The ``producer`` of node ``node``'s blocks on the in-memory bus (in place of a zenoh session id)."""
    return f"memory:{node}"


class MemorySubscriber(BlockReceiver):
    """A subscriber on the hub: the reader's checks of :class:`BlockReceiver`, fed by the hub."""

    def __init__(self, hub: MemoryHub, key: str, **kwargs: Any):
        kwargs.pop("capacity", None)  # nothing is queued on the memory bus
        p = hub.params
        kwargs.setdefault("max_bytes", p.max_block_bytes)
        kwargs.setdefault("max_channels", p.max_channels)
        super().__init__(key, log_interval_s=p.log_interval_s, **kwargs)
        self._hub = hub

    def close(self) -> None:
        self._hub._unsubscribe(self)


class MemoryHub:
    """The router of an in-process bench: keys to subscribers, node names to nodes."""

    def __init__(self, bench: str = "inprocess", params: TransportParams | None = None):
        self.bench = keys.check_name(bench, "bench name")
        self.params = params or TransportParams()
        self.nodes: dict[str, MemoryNode] = {}
        self._subs: dict[str, list[MemorySubscriber]] = {}
        self._lock = threading.Lock()

    # -------------------------------------------------------------- data
    def subscriber(self, node: str, stream: str, **kwargs: Any) -> MemorySubscriber:
        """Subscribe to ``cmfm/<bench>/<node>/<stream>`` (an observer, or a node's input)."""
        key = keys.stream(self.bench, node, stream)
        kwargs.setdefault("producer", memory_producer(node))
        sub = MemorySubscriber(self, key, **kwargs)
        with self._lock:
            self._subs.setdefault(key, []).append(sub)
        return sub

    def _unsubscribe(self, sub: MemorySubscriber) -> None:
        with self._lock:
            subs = self._subs.get(sub.key, [])
            if sub in subs:
                subs.remove(sub)

    def deliver(self, key: str, payload: bytes) -> None:
        """Hand one encoded block to every subscriber of ``key``, in subscription order."""
        with self._lock:
            subs = list(self._subs.get(key, ()))
        for sub in subs:
            sub.handle(key, payload)

    # -------------------------------------------------------------- nodes and commands
    def node(self, name: str) -> MemoryNode:
        """A new node ``name`` on this hub (the counterpart of opening a :class:`Node`)."""
        if name in self.nodes:
            raise ValueError(f"node {name!r} already exists on the in-process bench")
        node = MemoryNode(self, name)
        self.nodes[name] = node
        return node

    def _node(self, name: str, what: str) -> MemoryNode:
        try:
            return self.nodes[name]
        except KeyError:
            raise CommandError(f"{what}: no node {name!r} on the in-process bench") from None

    def call(self, node: str, command: str, payload: Mapping[str, Any] | None = None) -> Any:
        """Run ``command`` on ``node`` through the JSON payload and reply envelope; its result.

        Raises
        ------
        CommandError
            for an unknown node or command, or a handler that raised (the message names it).
        """
        what = f"command {command!r} on node {node!r} of bench {self.bench!r}"
        n = self._node(node, what)
        reply, is_error = n.serve_command(command, json.dumps(dict(payload or {})).encode())
        return decode_reply(reply.encode(), is_error, what)

    def query(self, node: str, stream: str, payload: Mapping[str, Any] | None = None) -> bytes:
        """The bytes of ``node``'s queryable ``stream`` (CommandError for an error reply)."""
        what = f"query {stream!r} on node {node!r} of bench {self.bench!r}"
        n = self._node(node, what)
        handler = n.queryables.get(stream)
        if handler is None:
            raise CommandError(f"{what}: no such queryable")
        try:
            return handler(json.loads(json.dumps(dict(payload or {}))))
        except Exception as exc:
            raise CommandError(f"{what} failed: {exc}") from None

    def status(self, node: str) -> dict[str, Any]:
        """``node``'s status object, as its ``status`` queryable would reply it."""
        n = self._node(node, f"status of node {node!r}")
        return json.loads(json.dumps(n.status(), default=json_default))


class MemoryNode:
    """One node on a :class:`MemoryHub`: the part of :class:`bench.transport.node.Node` the node code
    uses."""

    def __init__(self, hub: MemoryHub, name: str):
        self.hub = hub
        self.bench = hub.bench
        self.params = hub.params
        self.name = keys.check_name(name, "node name")
        self.state = "ready"
        self.status_fn: Callable[[], Mapping[str, Any]] | None = None
        self.commands: dict[str, CommandHandler] = {}
        self.queryables: dict[str, BytesHandler] = {}
        self._publishers: list[BlockPublisher] = []
        self._subscribers: list[MemorySubscriber] = []

    stopping = False
    """An in-process node stops when its executor does; it never requests a stop itself."""

    def publisher(self, stream: str, channels: Sequence[str], units: Sequence[str], fs_hz: float,
                  **kwargs: Any) -> BlockPublisher:
        key = keys.stream(self.bench, self.name, stream)
        kwargs.pop("monitor_decimation", None)  # no outside observers on the in-memory bus: no monitor copy
        kwargs.setdefault("producer", memory_producer(self.name))
        pub = BlockPublisher(key, channels, units, fs_hz, lambda payload: self.hub.deliver(key, payload), **kwargs)
        self._publishers.append(pub)
        return pub

    def subscriber(self, node: str, stream: str, **kwargs: Any) -> MemorySubscriber:
        sub = self.hub.subscriber(node, stream, **kwargs)
        self._subscribers.append(sub)
        return sub

    def add_command(self, name: str, handler: CommandHandler) -> None:
        keys.check_name(name, "command name")
        if name in self.commands:
            raise ValueError(f"command {name!r} is already defined on node {self.name!r}")
        self.commands[name] = handler

    def add_queryable(self, stream: str, handler: BytesHandler) -> None:
        keys.check_name(stream, "stream name")
        self.queryables[stream] = handler

    def serve_command(self, name: str, raw: bytes) -> tuple[str, bool]:
        """The reply envelope of command ``name`` and whether it is an error reply."""
        if name not in self.commands:
            known = ", ".join(sorted(self.commands))
            return encode_reply(self.name, name, error=f"unknown command {name!r} on node {self.name!r} "
                                                       f"(known: {known})"), True
        try:
            result = self.commands[name](json.loads(raw))
        except Exception as exc:
            return encode_reply(self.name, name, error=f"{type(exc).__name__}: {exc}"), True
        return encode_reply(self.name, name, result), False

    def set_state(self, state: str) -> None:
        self.state = str(state)

    def flush(self, timeout_s: float | None = None, *, warn: bool = True) -> bool:
        """Every block is delivered when ``put`` returns: nothing to wait for."""
        return True

    def status(self) -> dict[str, Any]:
        body: dict[str, Any] = {
            "bench": self.bench, "node": self.name, "state": self.state, "mode": "in-process",
            "commands": sorted(self.commands),
            "publishers": {p.key: p.status() for p in self._publishers},
            "subscribers": {s.key: s.status() for s in self._subscribers},
        }
        if self.status_fn is not None:
            body.update(self.status_fn())
        return body

    def close(self) -> None:
        for sub in self._subscribers:
            sub.close()
        for pub in self._publishers:
            pub.close()
