"""Start a bench's node processes, wait until they are up, stop them all; stop a bench by name.

::

    with launch({"platform": [...argv...], "meter": [...], "estimator": [...]}, "default") as bench:
        bench.wait()            # until Ctrl-C or a node process exits; then every process is stopped

:func:`launch` first starts the rendezvous router (``python -m bench.transport.router``) on the bench's
rendezvous endpoint and waits for its liveliness token, then starts every node with :mod:`subprocess`
(never a fork of a process with an open session) and waits until each node's token
``cmfm/<bench>/<node>/alive`` appears. A node that exits first, or whose token does not appear within
``transport.ready_timeout_s``, stops the launch with a :class:`LaunchError` naming it. Each child runs in
its own session (so a terminal's Ctrl-C reaches only the launcher, which stops the nodes in order:
SIGINT, then SIGTERM, then SIGKILL, each after ``transport.stop_grace_s``; the router last) and gets
``$CMFM_LAUNCHER_PID``, so it stops by itself if the launcher dies.

:func:`down` stops a running bench from any process, on any machine, with ``cmd/shutdown``.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zenoh

from bench.transport import keys
from bench.transport.node import DATA_ENDPOINT_ENV, LAUNCHER_PID_ENV, LivelinessWatcher, all_status, shutdown_bench
from bench.transport.session import ZIDS_ENV, TransportParams, new_zid, open_session, rendezvous_endpoint

log = logging.getLogger(__name__)



class LaunchError(RuntimeError):
    """A node that could not be started, did not come up, or exited; the message names it."""


@dataclass
class NodeProcess:
    """One started process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen[bytes]
    log_path: Path | None

    def describe_exit(self) -> str:
        where = f"; see {self.log_path}" if self.log_path else ""
        return f"node {self.name!r} {exit_cause(self.proc.returncode)}{where}"

    def stopped(self) -> bool:
        """Whether the process is stopped (SIGSTOP, state ``T`` in ``/proc/<pid>/stat``; Linux)."""
        return process_state(self.proc.pid) in ("T", "t")


def exit_cause(returncode: int | None) -> str:
    """``"killed by SIGKILL"``, ``"exited with status 1"`` or ``"running"``."""
    if returncode is None:
        return "running"
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exited with status {returncode}"


def process_state(pid: int) -> str:
    """The one-letter state of process ``pid`` from ``/proc`` (``R``, ``S``, ``T``, ``Z``...; "" if unknown)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[-1].split()[0]
    except (OSError, IndexError):
        return ""


def free_local_endpoint() -> str:
    """``tcp/127.0.0.1:<port>`` on a port that was free a moment ago."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Launcher:
    """The processes of one bench (see the module docstring); normally made by :func:`launch`.

    Parameters
    ----------
    bench : str
        Bench name.
    params : TransportParams
        The ``[transport]`` section (rendezvous, timeouts); the router gets the same (``--transport``).
    log_dir : path, optional
        Each process's stdout and stderr go to ``<log_dir>/<name>.log``; default: this process's.
    env : mapping, optional
        Extra environment variables for every child.
    connect, listen, config_file
        Endpoint overrides / Zenoh config file of the launcher's own session, a zenoh client of the
        router (default: connect to the rendezvous endpoint).
    """

    def __init__(self, bench: str, params: TransportParams, *, log_dir: str | Path | None = None, env: Mapping[str, str] | None = None,
                 connect: Sequence[str] | None = None, listen: Sequence[str] | None = None,
                 config_file: str | Path | None = None):
        self.bench = keys.check_name(bench, "bench name")
        self.params = params
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.env = {**os.environ, **(env or {}), LAUNCHER_PID_ENV: str(os.getpid())}
        # glibc gives each thread that allocates its own arena (8 per core), and a node works on its
        # subscriber threads: each arena kept its freed blocks (transport.node_malloc_arenas).
        self.env.setdefault("MALLOC_ARENA_MAX", str(params.node_malloc_arenas))
        # Fixed thresholds (not glibc's adaptive ones): a non-main arena is otherwise trimmed after each
        # large free, and every block faults its temporaries in again (transport.node_malloc_threshold_mib).
        for name in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):
            self.env.setdefault(name, str(params.node_malloc_threshold_mib * 2**20))
        self.rendezvous = rendezvous_endpoint(params, bench)
        self.processes: list[NodeProcess] = []
        self._stack = ExitStack()
        self._logs: list[IO[bytes]] = []
        self._session_args = {"connect": connect, "listen": listen, "config_file": config_file}
        self.session: zenoh.Session | None = None
        self.watcher: LivelinessWatcher | None = None
        self.data_endpoint: str | None = self.env.get(DATA_ENDPOINT_ENV) or None
        self.zids: dict[str, str] = {}

    def assign_zids(self, names: Sequence[str]) -> dict[str, str]:
        """Give each process ``names`` (and this launcher) a zenoh id, passed to every child in
        ``$CMFM_ZIDS``: the router then lets only node ``n``'s session publish and serve under
        ``cmfm/<bench>/<n>/``, and each node accepts its inputs only from their producer's session.
        Call before starting anything."""
        self.zids = {n: new_zid() for n in [keys.ROUTER_NODE, *names, "launcher"]}
        self.env[ZIDS_ENV] = json.dumps(self.zids)
        return self.zids

    # ------------------------------------------------------------------ start
    def open(self, timeout_s: float | None = None) -> None:
        """Open the launcher's own session (a zenoh client of the router) and its liveliness watch.

        Retries until the router answers or ``timeout_s`` (default ``transport.ready_timeout_s``) passes;
        fails early, naming it, if the router process started by :meth:`start_router` exits.
        """
        if self.session is not None:
            return
        timeout_s = self.params.ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                session = open_session(self.params, self.bench, mode="client", connect_timeout_ms=self.params.open_attempt_ms,
                                       zid=self.zids.get("launcher"), **self._session_args)
                break
            except RuntimeError as exc:
                router = [p for p in self.exited() if p.name == keys.ROUTER_NODE]
                if router:
                    raise LaunchError(router[0].describe_exit()) from None
                if time.monotonic() > deadline:
                    raise LaunchError(f"no router of bench {self.bench!r} reachable within {timeout_s} s: {exc}") from None
                time.sleep(self.params.launcher_poll_s)
        self.session = self._stack.enter_context(session)
        self.watcher = LivelinessWatcher(self.session, keys.all_alive(self.bench),
                                         join_timeout_s=self.params.thread_join_timeout_s)
        self._stack.callback(self.watcher.close)

    def start_router(self, listen: Sequence[str] | None = None) -> NodeProcess:
        """Start the rendezvous router (listening on ``listen``, default the rendezvous endpoint).

        The router process also runs the bench's private data router, on a free loopback port handed to
        every process started afterwards in ``$CMFM_DATA_ENDPOINT`` (``docs/topics.md``, "Observers").
        """
        self.data_endpoint = self.env.get(DATA_ENDPOINT_ENV) or free_local_endpoint()
        self.env[DATA_ENDPOINT_ENV] = self.data_endpoint
        argv = [sys.executable, "-m", "bench.transport.router", "--bench", self.bench]
        for ep in listen or [self.rendezvous]:
            argv += ["--listen", ep]
        argv += ["--transport", self.params.to_json()]
        proc = self.start(keys.ROUTER_NODE, argv)
        try:
            self.open()
            self.wait_ready([keys.ROUTER_NODE])
        except LaunchError as exc:
            raise LaunchError(f"{exc} (is the rendezvous endpoint {self.rendezvous} in use, e.g. by a running "
                              f"bench {self.bench!r}? `bench down --bench {self.bench}` stops it)") from None
        return proc

    def start(self, name: str, argv: Sequence[str]) -> NodeProcess:
        """Start one node process (does not wait for it: see :meth:`wait_ready`)."""
        keys.check_name(name, "node name")
        if any(p.name == name for p in self.processes):
            raise LaunchError(f"node {name!r} is started twice")
        out: Any = None
        log_path = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.log_dir / f"{name}.log"
            out = open(log_path, "ab")  # noqa: SIM115 - closed in stop()
            self._logs.append(out)
        try:
            proc = subprocess.Popen(list(argv), env=self.env, stdin=subprocess.DEVNULL, stdout=out,
                                    stderr=subprocess.STDOUT if out is not None else None,
                                    start_new_session=True)
        except OSError as exc:
            raise LaunchError(f"cannot start node {name!r} ({argv[0]}): {exc}") from None
        node = NodeProcess(name, list(argv), proc, log_path)
        self.processes.append(node)
        log.info("started node %s (pid %d)", name, proc.pid)
        return node

    def restart(self, name: str) -> NodeProcess:
        """Start node ``name`` again with its command line, after its process exited (or was killed)."""
        old = [p for p in self.processes if p.name == name]
        if not old:
            raise LaunchError(f"node {name!r} was never started")
        if old[-1].proc.poll() is None:
            old[-1].proc.kill()
            old[-1].proc.wait()
        self.processes.remove(old[-1])
        return self.start(name, old[-1].argv)

    def wait_ready(self, names: Sequence[str], timeout_s: float | None = None) -> None:
        """Wait until the liveliness token of every node in ``names`` is visible.

        Raises
        ------
        LaunchError
            naming the node if one of the started processes exits first, or naming the nodes whose
            token is missing after ``timeout_s`` (default ``transport.ready_timeout_s``).
        """
        timeout_s = self.params.ready_timeout_s if timeout_s is None else timeout_s
        self.open(timeout_s)
        assert self.watcher is not None
        want = {keys.alive(self.bench, n): n for n in names}
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [n for k, n in want.items() if k not in self.watcher.alive()]
            if not missing:
                return
            exited = self.exited()
            if exited:
                raise LaunchError(exited[0].describe_exit() + " before all nodes were ready")
            if time.monotonic() > deadline:
                raise LaunchError(f"node(s) {', '.join(missing)} of bench {self.bench!r} not alive after "
                                  f"{timeout_s} s (no liveliness token {keys.alive(self.bench, missing[0])})")
            self.watcher.wait(lambda alive: set(want) <= alive, self.params.launcher_poll_s)

    # ------------------------------------------------------------------ run
    def exited(self) -> list[NodeProcess]:
        """The started processes that have exited."""
        return [p for p in self.processes if p.proc.poll() is not None]

    def alive(self) -> set[str]:
        """Names of the nodes of this bench whose liveliness token is visible."""
        return {keys.parse(k).node for k in self.watcher.alive()} if self.watcher else set()

    def status(self, timeout_s: float | None = None) -> dict[str, dict[str, Any]]:
        """Status of every node that answers, by name."""
        self.open()
        assert self.session is not None
        return all_status(self.session, self.bench, timeout_s=timeout_s or self.params.query_timeout_s)

    def wait(self, timeout_s: float | None = None) -> list[NodeProcess]:
        """Block until a process exits (returned) or ``timeout_s`` passes (empty list).

        SIGTERM to the launcher is turned into KeyboardInterrupt here, so ``with launch(...)`` stops the
        nodes in both cases.
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        restore = None
        if sys.platform != "win32" and _is_main_thread():
            restore = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
        try:
            while True:
                exited = self.exited()
                if exited:
                    return exited
                if deadline is not None and time.monotonic() > deadline:
                    return []
                time.sleep(self.params.launcher_poll_s)
        finally:
            if restore is not None:
                signal.signal(signal.SIGTERM, restore)

    # ------------------------------------------------------------------ stop
    def stop(self, kill: Sequence[str] = ()) -> dict[str, int | None]:
        """Stop every process: nodes first (newest first), the router last; returns exit statuses.

        A stopped process (SIGSTOP) and the nodes named in ``kill`` (known to be hung) get SIGKILL at
        once instead of waiting out the grace periods of SIGINT and SIGTERM.
        """
        now = [p for p in self.processes if p.proc.poll() is None and (p.name in kill or p.stopped())]
        for p in now:
            log.warning("node %s is hung or stopped: killed at once", p.name)
            self._kill(p)
        nodes = [p for p in reversed(self.processes) if p.name != keys.ROUTER_NODE]
        routers = [p for p in self.processes if p.name == keys.ROUTER_NODE]
        for group in (nodes, routers):
            self._stop_group(group)
        for f in self._logs:
            f.close()
        self._logs.clear()
        self._stack.close()
        self.session = None
        self.watcher = None
        return {p.name: p.proc.returncode for p in self.processes}

    @staticmethod
    def _kill(p: NodeProcess) -> None:
        for sig in (signal.SIGKILL, signal.SIGCONT):
            try:
                p.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def _stop_group(self, group: list[NodeProcess]) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p in group if p.proc.poll() is None]
            if not running:
                return
            for p in running:
                try:
                    p.proc.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + self.params.stop_grace_s
            while time.monotonic() < deadline and any(p.proc.poll() is None for p in running):
                for p in running:
                    if sig != signal.SIGKILL and p.proc.poll() is None and p.stopped():
                        log.warning("node %s is stopped: killed at once", p.name)
                        self._kill(p)
                time.sleep(self.params.launcher_poll_s)
            for p in running:
                if p.proc.poll() is None and sig != signal.SIGKILL:
                    log.warning("node %s did not stop on %s", p.name, signal.Signals(sig).name)
        for p in group:
            p.proc.wait()

    def __enter__(self) -> Launcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


def launch(
    nodes: Mapping[str, Sequence[str]],
    bench: str,
    *,
    params: TransportParams | None = None,
    start_router: bool = True,
    router_listen: Sequence[str] | None = None,
    log_dir: str | Path | None = None,
    env: Mapping[str, str] | None = None,
    ready_timeout_s: float | None = None,
    identities: bool = True,
) -> Launcher:
    """Start the router and the nodes of a bench and wait until all are alive.

    Parameters
    ----------
    nodes : mapping of str to argv
        Node name -> command line (e.g. ``[sys.executable, "-m", "bench.nodes", "meter", "--bench", bench]``).
        The process must run a :class:`~bench.transport.node.Node` with that name and bench.
    bench : str
        Bench name.
    params : TransportParams, optional
        Default: the defaults, ``TransportParams()`` (the caller builds them from its config).
    start_router : bool
        False when a router is already running elsewhere (bench over several machines).
    router_listen : sequence of str, optional
        The router's listen endpoints (default: the rendezvous endpoint).
    log_dir, env
        See :class:`Launcher`.
    ready_timeout_s : float, optional
        Default ``transport.ready_timeout_s``.
    identities : bool
        Assign the processes zenoh ids (:meth:`Launcher.assign_zids`): only the bench's own sessions
        publish and serve its keys. False for a test harness that injects blocks itself.

    Returns
    -------
    Launcher
        Started; use it as a context manager (or call :meth:`Launcher.stop`) to stop everything.

    Raises
    ------
    LaunchError
        naming the node that failed; everything started so far is stopped first.
    """
    params = params or TransportParams()
    launcher = Launcher(bench, params, log_dir=log_dir, env=env)
    if identities:
        launcher.assign_zids(list(nodes))
    try:
        if start_router:
            launcher.start_router(router_listen)
        for name, argv in nodes.items():
            launcher.start(name, argv)
        launcher.wait_ready(list(nodes), ready_timeout_s)
    except BaseException:
        launcher.stop()
        raise
    return launcher


def down(bench: str, *, params: TransportParams | None = None, connect: Sequence[str] | None = None,
         listen: Sequence[str] | None = None, config_file: str | Path | None = None,
         timeout_s: float | None = None) -> set[str]:
    """Stop a running bench by name (``cmd/shutdown`` to every node, router included).

    Connects as a zenoh client of the bench's router. Returns the names of the nodes that acknowledged
    (empty when no router is reachable or nothing was running); raises
    :class:`~bench.transport.node.CommandError` naming the nodes still alive after ``timeout_s`` (default
    ``params.down_timeout_s``; ``params`` default: ``TransportParams()``).
    """
    params = params or TransportParams()
    timeout_s = params.down_timeout_s if timeout_s is None else timeout_s
    try:
        session = open_session(params, bench, mode="client", connect=connect, listen=listen, config_file=config_file,
                               connect_timeout_ms=round(1000 * params.query_timeout_s))
    except RuntimeError:
        return set()  # no router reachable: nothing of this bench is running here
    with session:
        return shutdown_bench(session, bench, timeout_s=timeout_s, params=params)
