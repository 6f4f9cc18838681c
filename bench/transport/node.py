"""A bench node process on Zenoh: session, liveliness, status and command queryables, clean shutdown.

A node (``bench platform``, ``bench meter``, ``bench estimator``, the rendezvous router) runs as::

    with Node(bench, "meter", params, connect=..., listen=...) as node:
        sensors = node.publisher("sensors", channels, units, fs_hz)
        node.add_command("start", start)          # cmfm/<bench>/meter/cmd/start, JSON in, JSON out
        node.set_state("running")
        while not node.stopping:                  # SIGINT, SIGTERM or cmd/shutdown end the loop
            sensors.put(next_block())

While inside the ``with`` block the node holds the liveliness token ``cmfm/<bench>/<node>/alive``,
answers ``cmfm/<bench>/<node>/status`` with JSON (state, counters of its streams, peers) and
``cmfm/<bench>/<node>/cmd/<name>`` with ``{"ok": true, "node": ..., "result": ...}`` or an error reply
``{"ok": false, "node": ..., "error": "..."}`` naming the problem (unknown command, bad JSON, a failing
handler). It watches the other nodes' tokens of its bench and calls ``on_peer(name, alive)`` when one
appears or leaves (a killed process is seen gone within milliseconds, a hung one after the lease), and
puts a heartbeat on ``cmfm/<bench>/<node>/heartbeat`` every ``[transport] heartbeat_s`` from a thread of its own
(the executor's hung-node watchdog). With ``$CMFM_DATA_ENDPOINT`` (set by the launcher) its streams go
through a second session on the bench's private data router (:attr:`Node.data_session`).

Queries are served by one Python thread per queryable (zenoh's callbacks never block); command
handlers run on that thread, so they must be quick and thread-safe with the node's main loop.
The client helpers at the end (:func:`call`, :func:`get_status`, :func:`shutdown_bench`, ...) work from any
session of the same bench, on any machine.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import zenoh

from bench.transport import keys
from bench.transport.protocol import (
    CommandError,
    QueryServer,
    Served,
    decode_zenoh_reply,
    decode_zenoh_status,
    encode_reply,
    json_default,
    parse_payload,
)
from bench.transport.session import TransportParams, bench_zids, open_session
from bench.transport.shm import ShmPool
from bench.transport.streams import StreamPublisher, StreamSubscriber

log = logging.getLogger(__name__)

LAUNCHER_PID_ENV = "CMFM_LAUNCHER_PID"
"""Set by the launcher to its pid: a node stops by itself when that process no longer exists."""
SHUTDOWN = "shutdown"
"""Built-in command of every node: reply, then stop."""
ROUTER_ADMIN = "@/*/router"
"""Admin-space key of the zenoh routers (read-only, enabled on the bench's router), used by :meth:`Node.flush`."""
DATA_ENDPOINT_ENV = "CMFM_DATA_ENDPOINT"
"""Set by the launcher: the endpoint of the bench's private data router. A node then carries its streams
(publishers, subscribers, flush) on a second session, a client of that router, and puts a best-effort
copy of every block on its public session for observers (``docs/topics.md``, "Observers")."""

CommandHandler = Callable[[dict[str, Any]], Any]
BytesHandler = Callable[[dict[str, Any]], bytes]


class LivelinessWatcher:
    """Track the liveliness tokens matching ``key_expr`` (with history) on a thread of its own.

    ``on_change(key, alive)`` is called on that thread for every token that appears or disappears;
    :meth:`close` waits at most ``join_timeout_s`` [s] for the thread.
    """

    def __init__(self, session: zenoh.Session, key_expr: str,
                 on_change: Callable[[str, bool], None] | None = None, capacity: int = 64,
                 join_timeout_s: float = TransportParams.thread_join_timeout_s):
        self.key_expr = key_expr
        self.join_timeout_s = join_timeout_s
        self.on_change = on_change
        self._alive: set[str] = set()
        self._cond = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(key_expr, zenoh.handlers.FifoChannel(capacity),
                                                            history=True)
        self._thread = threading.Thread(target=self._drain, args=(self._sub.handler,),
                                        name=f"liveliness {key_expr}", daemon=True)
        self._thread.start()

    def _drain(self, handler: Any) -> None:
        while True:
            try:
                sample = handler.recv()
            except zenoh.ZError:
                return
            key = str(sample.key_expr)
            alive = sample.kind == zenoh.SampleKind.PUT
            with self._cond:
                (self._alive.add if alive else self._alive.discard)(key)
                self._cond.notify_all()
            if self.on_change is not None:
                try:
                    self.on_change(key, alive)
                except Exception:
                    log.exception("liveliness callback for %s failed", key)

    def alive(self) -> set[str]:
        """The keys currently alive."""
        with self._cond:
            return set(self._alive)

    def wait(self, predicate: Callable[[set[str]], bool], timeout_s: float) -> bool:
        """Wait until ``predicate(alive keys)`` holds; returns whether it did within ``timeout_s``."""
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self._alive), timeout_s)

    def close(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None
            self._thread.join(self.join_timeout_s)


def _process_exists(pid: int | None) -> bool:
    if pid is None or pid <= 0:  # never signal process groups (kill(0 or -n, 0))
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:  # Linux: a killed launcher not yet reaped by its parent is a zombie, i.e. gone
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


class Node:
    """One bench process on Zenoh; use as a context manager (module docstring).

    Parameters
    ----------
    bench, name : str
        Bench and node names (validated by :func:`bench.transport.keys.check_name`).
    params : TransportParams
        The ``[transport]`` section.
    mode : {"client", "peer", "router"}, optional
        Default ``params.node_mode``; ``"router"`` for the rendezvous process.
    connect, listen, config_file
        Endpoint overrides and Zenoh JSON5 config file (:func:`bench.transport.session.session_config`).
    on_peer : callable(str, bool), optional
        Called with a peer's node name and whether it is alive now (not for this node itself), on the
        liveliness thread.
    status_fn : callable() -> dict, optional
        Extra fields merged into every status reply (called on the status thread).
    handle_signals : bool
        Install SIGINT/SIGTERM handlers that stop the node (only when entered on the main thread).
    launcher_pid : int, optional
        Stop when the process with this pid no longer exists (default: ``$CMFM_LAUNCHER_PID`` if set).
        A pid, not "the parent", so that a wrapper between launcher and node does not matter.
    """

    def __init__(
        self,
        bench: str,
        name: str,
        params: TransportParams,
        *,
        mode: str | None = None,
        connect: Sequence[str] | None = None,
        listen: Sequence[str] | None = None,
        config_file: str | Path | None = None,
        on_peer: Callable[[str, bool], None] | None = None,
        status_fn: Callable[[], Mapping[str, Any]] | None = None,
        handle_signals: bool = True,
        launcher_pid: int | None = None,
        data_endpoint: str | None = None,
    ):
        self.bench = keys.check_name(bench, "bench name")
        self.name = keys.check_name(name, "node name")
        self.params = params
        self.mode = mode or params.node_mode
        self.zids = bench_zids()  # the launcher's ids of the bench's processes: this one's, its producers'
        self._session_args = {"mode": self.mode, "connect": connect, "listen": listen, "config_file": config_file,
                              "zid": self.zids.get(self.name)}
        self.on_peer = on_peer
        self.status_fn = status_fn
        self.handle_signals = handle_signals
        if launcher_pid is None and os.environ.get(LAUNCHER_PID_ENV, "").isdigit():
            launcher_pid = int(os.environ[LAUNCHER_PID_ENV])
        self.launcher_pid = launcher_pid
        if data_endpoint is None:
            data_endpoint = os.environ.get(DATA_ENDPOINT_ENV) or None
        self.data_endpoint = data_endpoint
        self.stop_event = threading.Event()
        self.stop_reason = ""
        self.state = "starting"
        self._commands: dict[str, CommandHandler] = {SHUTDOWN: self._cmd_shutdown}
        self._queryables: dict[str, BytesHandler] = {}
        self._publishers: list[StreamPublisher] = []
        self._subscribers: list[StreamSubscriber] = []
        self._stack: ExitStack | None = None
        self._session: zenoh.Session | None = None
        self._data: zenoh.Session | None = None
        self._shm: ShmPool | None = None
        """The shared-memory pool of the streams on the data router (``[transport] data_shared_memory``)."""
        self._watcher: LivelinessWatcher | None = None
        self._old_handlers: dict[int, Any] = {}
        self._t0 = time.monotonic()

    # ------------------------------------------------------------------ lifecycle
    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            raise RuntimeError(f"node {self.name!r} is not open (use it in a with block)")
        return self._session

    @property
    def data_session(self) -> zenoh.Session:
        """The session that carries the node's streams: the private data router's when the bench has
        one (``data_endpoint``), else :attr:`session`."""
        if self._data is not None:
            return self._data
        return self.session

    @property
    def stopping(self) -> bool:
        """True once a stop was requested (signal, ``cmd/shutdown``, launcher gone, :meth:`request_stop`)."""
        return self.stop_event.is_set()

    def request_stop(self, reason: str) -> None:
        """Ask the node's main loop to end (thread-safe, idempotent)."""
        if not self.stop_event.is_set():
            self.stop_reason = reason
            log.info("node %s/%s stopping: %s", self.bench, self.name, reason)
            self.stop_event.set()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until a stop is requested; returns whether it was."""
        return self.stop_event.wait(timeout_s)

    def __enter__(self) -> Node:
        stack = ExitStack()
        try:
            self._session = stack.enter_context(open_session(self.params, self.bench, **self._session_args))
            if self.data_endpoint:
                # The data path: a session of its own on the bench's private data router (as a router
                # process: that router itself). Closed after the streams, before the public session.
                # The same zenoh id as the public session: the data router's access control (identity_acl)
                # and the consumers' producer check know each process by it.
                zid = self.zids.get(self.name)
                if self.mode == "router":
                    data = open_session(self.params, self.bench, mode="router", connect=[],
                                        listen=[self.data_endpoint], zid=zid, data_path=True)
                else:
                    data = open_session(self.params, self.bench, mode="client", connect=[self.data_endpoint],
                                        zid=zid, data_path=True)
                    if self.params.data_shared_memory:
                        self._shm = ShmPool(self.params.data_shm_pool_mib * 2**20, owner=f"node {self.name}",
                                            wait_s=self.params.data_shm_wait_s,
                                            poll_s=self.params.data_shm_wait_poll_s)
                self._data = stack.enter_context(data)
            stack.callback(self._close_streams)
            status = QueryServer(self._session, keys.status(self.bench, self.name), self._serve_status,
                                 join_timeout_s=self.params.thread_join_timeout_s)
            stack.callback(status.close)
            cmds = QueryServer(self._session, keys.commands(self.bench, self.name), self._serve_command,
                               join_timeout_s=self.params.thread_join_timeout_s)
            stack.callback(cmds.close)
            for stream, handler in self._queryables.items():
                self._serve_queryable(stack, stream, handler)
            self._watcher = LivelinessWatcher(self._session, keys.all_alive(self.bench), self._peer_changed,
                                              join_timeout_s=self.params.thread_join_timeout_s)
            stack.callback(self._watcher.close)
            self._install_signals(stack)
            if self.launcher_pid is not None:
                threading.Thread(target=self._watch_launcher, name="launcher watch", daemon=True).start()
            stack.callback(self.stop_event.set)  # ends the launcher watch and the heartbeat
            self._start_heartbeat(stack)
            self.state = "ready"
            # The token last: whoever sees it can query status and commands at once.
            token = self._session.liveliness().declare_token(keys.alive(self.bench, self.name))
            stack.callback(token.undeclare)
            # Declarations travel in order: once the router answers, it knows the queryables and token,
            # so any other process can query this node as soon as the with block is entered.
            self.flush(warn=False)
        except BaseException:
            stack.close()
            self._session = None
            raise
        self._stack = stack
        return self

    def __exit__(self, *exc: object) -> None:
        if self._session is not None and any(p.blocks for p in self._publishers):
            self.flush()
        self.state = "stopped"
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.close()
        self._session = self._data = None

    def flush(self, timeout_s: float | None = None, *, warn: bool = True) -> bool:
        """Wait until the router has taken every block this node has put so far; returns success.

        Observed with zenoh 1.10: a process that exits while its blocks still wait in the socket
        buffers (a consumer was slow) can lose them, silently, as nothing follows that would reveal the
        gap. A query to the router's admin space (:data:`ROUTER_ADMIN`) travels behind the blocks on the
        same link, so its reply means the router has read them all (it delivers them on its own). Called on leaving the ``with`` block when
        anything was published; waits at most ``timeout_s`` (default ``transport.query_timeout_s``).
        """
        if self.mode == "router":
            return True
        timeout_s = self.params.query_timeout_s if timeout_s is None else timeout_s
        replies = list(self.data_session.get(ROUTER_ADMIN, timeout=timeout_s,
                                        congestion_control=zenoh.CongestionControl.BLOCK))
        if not replies and warn:
            log.warning("node %s/%s: no reply from the router within %s s; blocks in flight may be lost",
                        self.bench, self.name, timeout_s)
        return bool(replies)

    def _close_streams(self) -> None:
        for sub in self._subscribers:
            sub.close()
        for pub in self._publishers:
            pub.close()

    def _start_heartbeat(self, stack: ExitStack) -> None:
        """Put a tiny heartbeat every ``[transport] heartbeat_s`` from a thread of its own, independent of the
        node's work: a busy node keeps beating (numpy releases the GIL, pure Python yields it every 5 ms),
        a stopped or frozen process does not. The executor's watchdog reads it
        (:mod:`bench.lab.node_executor`). Express, high priority, DROP: it never waits behind blocks."""
        pub = self.session.declare_publisher(keys.heartbeat(self.bench, self.name),
                                             congestion_control=zenoh.CongestionControl.DROP,
                                             priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        stop = threading.Event()
        pid = os.getpid()

        def beat() -> None:
            seq = 0
            while not stop.is_set():
                try:
                    pub.put(json.dumps({"node": self.name, "pid": pid, "seq": seq}))
                except zenoh.ZError:
                    return
                seq += 1
                stop.wait(self.params.heartbeat_s)

        thread = threading.Thread(target=beat, name="heartbeat", daemon=True)
        thread.start()

        def end() -> None:
            stop.set()
            thread.join(1.0)
            pub.undeclare()

        stack.callback(end)

    def _install_signals(self, stack: ExitStack) -> None:
        if not self.handle_signals or threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            old = signal.signal(sig, self._on_signal)
            stack.callback(signal.signal, sig, old)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.request_stop(f"signal {signal.Signals(signum).name}")

    def _watch_launcher(self) -> None:
        while not self.stop_event.wait(self.params.parent_poll_s):
            if not _process_exists(self.launcher_pid):
                self.request_stop(f"launcher process {self.launcher_pid} is gone")

    # ------------------------------------------------------------------ streams
    def publisher(self, stream: str, channels: Sequence[str], units: Sequence[str], fs_hz: float,
                  **kwargs: Any) -> StreamPublisher:
        """A :class:`StreamPublisher` on ``cmfm/<bench>/<node>/<stream>``, closed with the node and
        reported in its status."""
        kwargs.setdefault("params", self.params)
        if self._data is not None:
            kwargs.setdefault("monitor", self.session)  # the observers' best-effort copy
            kwargs.setdefault("shm", self._shm)
        pub = StreamPublisher(self.data_session, keys.stream(self.bench, self.name, stream), channels, units,
                              fs_hz, **kwargs)
        self._publishers.append(pub)
        return pub

    def subscriber(self, node: str, stream: str, **kwargs: Any) -> StreamSubscriber:
        """A :class:`StreamSubscriber` on another node's stream ``cmfm/<bench>/<node>/<stream>``, closed
        with this node and reported in its status (capacity defaults to the config's)."""
        kwargs.setdefault("params", self.params)
        kwargs.setdefault("producer", self.zids.get(node))  # a block from another session: foreign_producer
        sub = StreamSubscriber(self.data_session, keys.stream(self.bench, node, stream), **kwargs)
        self._subscribers.append(sub)
        return sub

    # ------------------------------------------------------------------ state, peers
    def set_state(self, state: str) -> None:
        """The state string reported in the status (e.g. "idle", "running", "error: ...")."""
        self.state = str(state)

    def peers(self) -> set[str]:
        """Names of the nodes of this bench currently alive (this node included)."""
        if self._watcher is None:
            return set()
        return {keys.parse(k).node for k in self._watcher.alive()}

    def wait_for_peers(self, names: Sequence[str], timeout_s: float) -> bool:
        """Wait until every node in ``names`` is alive; returns success."""
        if self._watcher is None:
            raise RuntimeError(f"node {self.name!r} is not open")
        want = {keys.alive(self.bench, n) for n in names}
        return self._watcher.wait(lambda alive: want <= alive, timeout_s)

    def _peer_changed(self, key: str, alive: bool) -> None:
        try:
            name = keys.parse(key).node
        except ValueError:
            return
        if name == self.name:
            return
        log.info("node %s/%s: peer %s %s", self.bench, self.name, name, "alive" if alive else "gone")
        if self.on_peer is not None:
            self.on_peer(name, alive)

    # ------------------------------------------------------------------ queryables
    def add_command(self, name: str, handler: CommandHandler) -> None:
        """Serve ``cmfm/<bench>/<node>/cmd/<name>``: ``handler(payload dict)`` returns a JSON-able result;
        raising (ValueError for bad arguments) gives an error reply with the message."""
        keys.check_name(name, "command name")
        if name in self._commands:
            raise ValueError(f"command {name!r} is already defined on node {self.name!r}")
        self._commands[name] = handler

    def status(self) -> dict[str, Any]:
        """The status reply (also served on ``cmfm/<bench>/<node>/status``)."""
        body: dict[str, Any] = {
            "bench": self.bench, "node": self.name, "state": self.state, "pid": os.getpid(),
            "host": socket.gethostname(), "uptime_s": round(time.monotonic() - self._t0, 3),
            "mode": self.mode, "data_endpoint": self.data_endpoint, "peers": sorted(self.peers()),
            "commands": sorted(self._commands),
            "publishers": {p.key: p.status() for p in self._publishers},
            "subscribers": {s.key: s.status() for s in self._subscribers},
            "shared_memory": None if self._shm is None else self._shm.status(),
        }
        if self.status_fn is not None:
            body.update(self.status_fn())
        return body

    def add_queryable(self, stream: str, handler: BytesHandler) -> None:
        """Serve ``cmfm/<bench>/<node>/<stream>`` as a queryable replying raw bytes (e.g. a block):
        ``handler(payload dict)`` returns them; raising gives an error reply (JSON envelope) naming why.
        Closed with the node."""
        keys.check_name(stream, "stream name")
        if stream in self._queryables:
            raise ValueError(f"queryable {stream!r} is already defined on node {self.name!r}")
        self._queryables[stream] = handler
        if self._stack is not None:  # the node is open: serve it now, closed with the node
            self._serve_queryable(self._stack, stream, handler)

    def _serve_queryable(self, stack: ExitStack, stream: str, handler: BytesHandler) -> None:
        server = QueryServer(self.session, keys.stream(self.bench, self.name, stream),
                             lambda key, raw: self._serve_bytes(key, raw, handler),
                             join_timeout_s=self.params.thread_join_timeout_s)
        stack.callback(server.close)

    def _serve_status(self, key: str, raw: bytes | None) -> Served:
        return True, keys.status(self.bench, self.name), json.dumps(self.status(), default=json_default)

    def _serve_bytes(self, key: str, raw: bytes | None, handler: BytesHandler) -> Served:
        stream = key.rsplit("/", 1)[-1]
        try:
            return True, key, handler(parse_payload(raw))
        except Exception as exc:
            return False, "", encode_reply(self.name, stream, error=f"{exc}")

    def _serve_command(self, key: str, raw: bytes | None) -> Served:
        name = key.rsplit("/", 1)[-1]
        if name not in self._commands:
            known = ", ".join(sorted(self._commands))
            return False, "", encode_reply(self.name, name, error=f"unknown command {name!r} on node {self.name!r} "
                                                                   f"(known: {known})")
        try:
            result = self._commands[name](parse_payload(raw))
        except Exception as exc:
            log.warning("command %s on %s/%s failed: %s", name, self.bench, self.name, exc)
            return False, "", encode_reply(self.name, name, error=f"{type(exc).__name__}: {exc}")
        return True, keys.command(self.bench, self.name, name), encode_reply(self.name, name, result)

    def _cmd_shutdown(self, payload: dict[str, Any]) -> dict[str, Any]:
        reason = payload.get("reason", "cmd/shutdown")
        # Stop after the reply has gone out: the main loop sees the event and leaves the with block.
        threading.Timer(self.params.shutdown_delay_s, self.request_stop, args=(str(reason),)).start()
        return {"stopping": True}


# ---------------------------------------------------------------------- client side
def call(session: zenoh.Session, bench: str, node: str, command: str,
         payload: Mapping[str, Any] | None = None, *, timeout_s: float = TransportParams.query_timeout_s) -> Any:
    """Run ``command`` on ``node`` and return its result.

    Raises
    ------
    CommandError
        naming the node and command if nobody answered within ``timeout_s`` or the reply is an error.
    """
    what = f"command {command!r} on node {node!r} of bench {bench!r}"
    replies = list(session.get(keys.command(bench, node, command), payload=json.dumps(dict(payload or {})),
                               timeout=timeout_s))
    if not replies:
        raise CommandError(f"{what}: no reply within {timeout_s} s (is the node running?)")
    return decode_zenoh_reply(replies[0], what)


def get_status(session: zenoh.Session, bench: str, node: str, *, timeout_s: float = TransportParams.query_timeout_s) -> dict[str, Any]:
    """The status of one node (CommandError if it does not answer)."""
    what = f"status of node {node!r} of bench {bench!r}"
    replies = list(session.get(keys.status(bench, node), timeout=timeout_s))
    if not replies:
        raise CommandError(f"{what}: no reply within {timeout_s} s (is the node running?)")
    return decode_zenoh_status(replies[0], what)


def all_status(session: zenoh.Session, bench: str, *, timeout_s: float = TransportParams.query_timeout_s) -> dict[str, dict[str, Any]]:
    """The status of every node of a bench that answers within ``timeout_s``, by node name."""
    out: dict[str, dict[str, Any]] = {}
    for reply in session.get(keys.all_status(bench), target=zenoh.QueryTarget.ALL,
                             consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s):
        body = decode_zenoh_status(reply, f"status of bench {bench!r}")
        if "node" in body:
            out[str(body["node"])] = body
    return out


def alive_nodes(session: zenoh.Session, bench: str, *, timeout_s: float = TransportParams.query_timeout_s) -> set[str]:
    """Names of the nodes of a bench whose liveliness token is visible now."""
    names = set()
    for reply in session.liveliness().get(keys.all_alive(bench), timeout=timeout_s):
        if reply.ok is not None:
            names.add(keys.parse(str(reply.ok.key_expr)).node)
    return names


def shutdown_bench(session: zenoh.Session, bench: str, *, timeout_s: float | None = None,
                   reason: str = "bench down", params: TransportParams | None = None) -> set[str]:
    """Send ``cmd/shutdown`` to every node of ``bench`` and wait until their tokens are gone.

    The nodes go first and the router last: a router that stopped at once could drop the shutdown
    queries it is still forwarding. A node that is still alive is sent the command again every
    ``params.shutdown_resend_s``. Works from any session connected to the bench (any machine). Returns the names of
    the nodes that acknowledged (empty when nothing was running).

    Raises
    ------
    CommandError
        naming the nodes still alive after ``timeout_s`` (default ``params.shutdown_timeout_s``; ``params``
        default: ``TransportParams()``).
    """
    params = params or TransportParams()
    deadline = time.monotonic() + (params.shutdown_timeout_s if timeout_s is None else timeout_s)

    def remaining() -> float:
        return max(params.gone_poll_s, deadline - time.monotonic())

    acked: set[str] = set()
    nodes = alive_nodes(session, bench, timeout_s=remaining())
    for group in (nodes - {keys.ROUTER_NODE}, nodes & {keys.ROUTER_NODE}):
        pending = set(group)
        next_send = 0.0
        while pending:
            now = time.monotonic()
            if now > deadline:
                raise CommandError(f"bench {bench!r}: nodes still alive after shutdown: {', '.join(sorted(pending))}")
            if now >= next_send:
                for node in sorted(pending):
                    try:
                        call(session, bench, node, SHUTDOWN, {"reason": reason}, timeout_s=min(remaining(), params.shutdown_resend_s))
                        acked.add(node)
                    except CommandError as exc:
                        log.info("shutdown of %s: %s", node, exc)
                next_send = time.monotonic() + params.shutdown_resend_s
            time.sleep(params.gone_poll_s)
            pending &= alive_nodes(session, bench, timeout_s=remaining())
    return acked
