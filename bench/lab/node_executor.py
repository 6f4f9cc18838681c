"""The bench's node processes on Zenoh as a run executor: :class:`NodeExecutor`.

Used as a context manager it starts the rendezvous router and the bench's nodes (``python -m
bench.nodes ...`` with the effective config written to a TOML file, so the nodes use exactly the
client's config) and stops them all on exit, error or Ctrl-C; or it attaches to a bench already up
(``bench up``) with ``launch=False``. Each run goes through :func:`bench.lab.executor.execute_run`, the
same path as the in-process bench; this module supplies the Zenoh side of it (:class:`BenchClient`):
commands and runs watched by :meth:`NodeExecutor.check_alive`, ``cmd/run_status`` rounds, the result
query, aborts. Before each run, nodes that exited are started again (and a node that stays hung or
invisible is restarted), so the next run can succeed.

The watch names the node that failed first and how (:class:`NodeFault`, ``docs/topics.md``, "Failures"):

- *killed*: its process exited (the launcher's process handle; its liveliness token goes at once too);
- *hung*: no heartbeat (``cmfm/<bench>/<node>/heartbeat``, every 0.1 s from a thread of its own) for
  ``[transport] hung_after_s`` when its process is stopped (SIGSTOP), for ``[transport] silent_after_s`` when it runs
  (or is on another machine). Independent of the link lease, which is long (10 s) so that load never
  drops a link;
- *link lost*: its token went while its process still runs;
- the *router* (killed, hung, or this client's link to it lost) when that explains the others' silence.

The failure is logged (stderr) the moment it is found, and the processes known to be hung are killed at
once on teardown, so the error is out within 2 s of the fault.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import zenoh

from bench.config import build, dumps
from bench.lab.executor import Progress, RunIncomplete, execute_run
from bench.nodes.common import NODE_NAMES, stream_rates
from bench.nodes.estimator_node import RESULT_STREAM
from bench.runs.setup import LabSetup, RunResult, RunSpec
from bench.transport import keys
from bench.transport.launcher import Launcher, LaunchError, NodeProcess, exit_cause, launch
from bench.transport.node import LivelinessWatcher, call, get_status
from bench.transport.protocol import CommandError, RunState, decode_zenoh_reply
from bench.transport.session import TransportParams, open_session, rendezvous_endpoint
from bench.transport.streams import StreamSubscriber, bench_subscriber

log = logging.getLogger(__name__)


class NodeFault(RunIncomplete):
    """A run ended by a failed process: ``node`` (``router`` included), ``cause`` (``killed``, ``hung``,
    ``link lost``, ``lost``) and ``detected_at`` (``time.monotonic()`` when the watch found it)."""

    def __init__(self, message: str, node: str, cause: str, detected_at: float):
        super().__init__(message)
        self.node = node
        self.cause = cause
        self.detected_at = detected_at


class HeartbeatWatch:
    """Arrival time of every node's latest heartbeat (``cmfm/<bench>/*/heartbeat``)."""

    def __init__(self, session: zenoh.Session, bench: str):
        self._last: dict[str, float] = {}
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(keys.all_heartbeats(bench), self._on_sample)

    def _on_sample(self, sample: Any) -> None:  # zenoh's callback thread: quick, never blocks
        try:
            node = keys.parse(str(sample.key_expr)).node
        except ValueError:
            return
        t = time.monotonic()
        with self._lock:
            self._last[node] = t

    def last(self, node: str) -> float | None:
        """``time.monotonic()`` of the latest heartbeat of ``node``; None before the first one."""
        with self._lock:
            return self._last.get(node)

    def forget(self, node: str) -> None:
        """Drop what was seen of ``node`` (it is restarted: wait for its first heartbeat again)."""
        with self._lock:
            self._last.pop(node, None)

    def close(self) -> None:
        if self._sub is not None:
            try:
                self._sub.undeclare()
            except zenoh.ZError:
                pass
            self._sub = None


def node_argv(name: str, bench: str, config_path: str | Path | None, realtime: bool = False) -> list[str]:
    """Command line of one node process (``python -m bench.nodes NAME --bench BENCH [--config FILE]``)."""
    argv = [sys.executable, "-m", "bench.nodes", name, "--bench", bench]
    if config_path is not None:
        argv += ["--config", str(config_path)]
    if realtime and name == "platform":
        argv.append("--realtime")
    return argv


class NodeExecutor:
    """Runs campaign runs through the node processes of one bench (module docstring).

    Parameters
    ----------
    cfg : mapping
        The effective config (as for ``lab_setup``); its ``[transport]`` section configures the bench.
    bench : str, optional
        Bench name; default ``repro-<pid>`` (unique per process on the machine).
    launch : bool
        Start the router and the nodes (default); False attaches to a bench that is already up.
    realtime : bool
        Start the platform with ``--realtime`` (paced at the sample clock).
    log_dir : path, optional
        Each process's output goes to ``<log_dir>/<node>.log``; default a temporary folder, removed on a
        clean exit and kept (and named in the error) otherwise.
    stall_timeout_s : float, optional
        A run without estimator progress for this long fails [s]; default ``[transport] stall_timeout_s``.
    """

    def __init__(self, cfg: Mapping[str, Any], bench: str | None = None, *, launch: bool = True,
                 realtime: bool = False, log_dir: str | Path | None = None,
                 stall_timeout_s: float | None = None, identities: bool = True):
        self.cfg = cfg
        self.bench = keys.check_name(bench or f"repro-{os.getpid()}", "bench name")
        self.params = build(TransportParams, cfg["transport"], "transport")
        self.rates = stream_rates(cfg)
        self.launch = launch
        self.realtime = realtime
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.stall_timeout_s = self.params.stall_timeout_s if stall_timeout_s is None else float(stall_timeout_s)
        self.poll_s = self.params.run_poll_s
        self.status_every_s = self.params.run_status_every_s
        self.status_max_every_s = self.params.run_status_max_every_s
        self.identities = identities
        self.launcher: Launcher | None = None
        self.session = None
        self.watcher: LivelinessWatcher | None = None
        self.config_path: Path | None = None
        self._stack = ExitStack()
        self._tmp: Path | None = None
        self._run_lock = threading.Lock()
        self.heartbeats: HeartbeatWatch | None = None
        self._gone_at: dict[str, float] = {}
        self._reported: NodeFault | None = None
        self._observer_session: zenoh.Session | None = None
        self._recorder_session: zenoh.Session | None = None
        self._attached_data_endpoint: str | None = None

    # -------------------------------------------------------------- lifecycle
    def __enter__(self) -> NodeExecutor:
        try:
            self._open()
        except BaseException:
            self.close(clean=False)
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(clean=exc_type is None)

    def _open(self) -> None:
        if not self.launch:
            try:
                session = open_session(self.params, self.bench, mode="client")
            except RuntimeError:
                raise RunIncomplete(f"bench {self.bench!r}: no router at {rendezvous_endpoint(self.params, self.bench)} "
                                    f"(start the bench with `bench up --bench {self.bench}`)") from None
            self.session = self._stack.enter_context(session)
            self.watcher = LivelinessWatcher(self.session, keys.all_alive(self.bench))
            self._stack.callback(self.watcher.close)
            if not self.watcher.wait(lambda alive: self._want() <= alive, self.params.ready_timeout_s):
                raise RunIncomplete(f"bench {self.bench!r}: node(s) {', '.join(sorted(self._missing()))} not "
                                    f"running (start the bench with `bench up --bench {self.bench}`)")
            self._watch_faults()
            return
        self._tmp = Path(tempfile.mkdtemp(prefix=f"cmfm-{self.bench}-"))
        self.config_path = self._tmp / "config.toml"
        self.config_path.write_text(dumps(self.cfg))
        logs = self.log_dir if self.log_dir is not None else self._tmp / "logs"
        self.launcher = launch({n: self.argv(n) for n in NODE_NAMES}, self.bench, params=self.params,
                               log_dir=logs, identities=self.identities)
        self.session, self.watcher = self.launcher.session, self.launcher.watcher
        self._watch_faults()
        self._wait_idle(NODE_NAMES)

    def _watch_faults(self) -> None:
        """Heartbeats and the time each token went (for :meth:`check_alive`)."""
        self.heartbeats = HeartbeatWatch(self.session, self.bench)
        tokens = LivelinessWatcher(self.session, keys.all_alive(self.bench), self._token_changed)
        self._stack.callback(tokens.close)
        self._stack.callback(self.heartbeats.close)

    def _token_changed(self, key: str, alive: bool) -> None:
        try:
            name = keys.parse(key).node
        except ValueError:
            return
        if alive:
            self._gone_at.pop(name, None)
        else:
            self._gone_at.setdefault(name, time.monotonic())

    def _wait_idle(self, names) -> None:
        """Wait until each node reports ``idle``: its token appears when its session opens, a little
        before the node has built its stages and can take a run."""
        deadline = time.monotonic() + self.params.ready_timeout_s
        for name in names:
            while True:
                try:
                    if get_status(self.session, self.bench, name)["state"] == RunState.IDLE:
                        break
                except CommandError:
                    pass
                if time.monotonic() > deadline:
                    raise RunIncomplete(f"bench {self.bench!r}: node {name} not idle after "
                                        f"{self.params.ready_timeout_s} s")
                time.sleep(self.poll_s)

    def close(self, clean: bool = True) -> None:
        """Stop every process started here (nodes, then the router; a hung one killed at once) and close
        the session."""
        if self.heartbeats is not None:
            hung = [n for n in (keys.ROUTER_NODE, *NODE_NAMES) if self._hung_for(n) is not None]
            self.heartbeats.close()
        else:
            hung = []
        if self.launcher is not None:
            self.launcher.stop(kill=hung)
            self.launcher = None
        self._stack.close()
        self.session = self.watcher = self._observer_session = self._recorder_session = None
        if self._tmp is not None and clean and self.log_dir is None:
            shutil.rmtree(self._tmp, ignore_errors=True)
        self._tmp = None

    def argv(self, name: str) -> list[str]:
        return node_argv(name, self.bench, self.config_path, self.realtime)

    @property
    def data_endpoint(self) -> str | None:
        """Endpoint of the bench's private data router (None: the streams go through the public one);
        attached to a running bench, the router's status tells it."""
        if self.launcher is not None:
            return self.launcher.data_endpoint
        if self._attached_data_endpoint is None and self.session is not None:
            try:
                status = get_status(self.session, self.bench, keys.ROUTER_NODE, timeout_s=self.params.query_timeout_s)
                self._attached_data_endpoint = status.get("data_endpoint") or ""
            except CommandError:
                return None
        return self._attached_data_endpoint or None

    @property
    def logs(self) -> Path | None:
        """Folder of the node logs (None when attached to a running bench)."""
        if self.launcher is None:
            return None
        return self.log_dir if self.log_dir is not None else self._tmp / "logs"

    # -------------------------------------------------------------- nodes
    def _want(self) -> set[str]:
        return {keys.alive(self.bench, n) for n in NODE_NAMES}

    def _missing(self) -> set[str]:
        alive = self.watcher.alive() if self.watcher is not None else set()
        return {keys.parse(k).node for k in self._want() - alive}

    def ensure_nodes(self) -> None:
        """Start again every node whose process exited or whose token stays missing (launched benches)."""
        if self.session is None:
            raise RuntimeError("NodeExecutor is not open (use it in a with block)")
        if self.launcher is None:
            missing = self._missing()
            if missing:
                raise RunIncomplete(f"bench {self.bench!r}: node(s) {', '.join(sorted(missing))} not running")
            return
        la = self.launcher
        router = [p for p in la.processes if p.name == keys.ROUTER_NODE]
        if router and router[-1].proc.poll() is not None:
            raise RunIncomplete(f"bench {self.bench!r}: {router[-1].describe_exit()}")
        restart = []
        for name in NODE_NAMES:
            p = self._proc(name)

            def healthy(p: NodeProcess | None = p, name: str = name) -> bool:
                return (p is not None and p.proc.poll() is None and name not in self._missing()
                        and self._hung_for(name) is None)

            if healthy():
                continue
            if p is not None and p.proc.poll() is None:
                # Running but hung or not visible: a short while to come back (a stopped process that
                # resumes, a link that reconnects), else it is restarted.
                deadline = time.monotonic() + self.params.recover_s
                while not healthy() and p.proc.poll() is None and not p.stopped() and time.monotonic() < deadline:
                    time.sleep(self.poll_s)
                if healthy():
                    continue
                log.warning("node %s is %s: restarting it", name, "stopped" if p.stopped() else "hung or invisible")
            if self.heartbeats is not None:
                self.heartbeats.forget(name)
            if p is None:
                la.start(name, self.argv(name))
            else:
                la.restart(name)
            restart.append(name)
        if restart:
            try:
                la.wait_ready(restart)
            except LaunchError as exc:
                raise RunIncomplete(f"bench {self.bench!r}: cannot restart {', '.join(restart)}: {exc}") from None
            self._wait_idle(restart)

    # -------------------------------------------------------------- one run
    drives_source = False

    def __call__(self, setup: LabSetup, spec: RunSpec, progress: Progress | None = None) -> RunResult:
        with self._run_lock:  # one run at a time per bench (concurrent callers wait)
            self.ensure_nodes()
            return execute_run(self, setup, spec, progress, start_timeout_s=self.params.start_run_timeout_s)

    def subscriber(self, node: str, stream: str, *, complete: bool = False, **kwargs: Any) -> StreamSubscriber:
        """An observer's subscription to ``node/stream`` of this bench (e.g. the Rerun bridge).

        On a session of its own (opened on first use): a slow observer in this process stalls only
        that session's receive path, never the watch's heartbeats and tokens on :attr:`session`. The
        copy it gets is best-effort (``docs/topics.md``, "Observers"): the FIFO of
        ``[transport] observer_capacity`` blocks absorbs the bursts of a run that streams faster than the
        observer takes them. With ``complete`` (the campaign's own recording, ``bench reproduce``) and a
        bench this executor launched, it subscribes on the private data router instead: every block, and a
        slow recorder holds the producer back as a node does, as it does in process."""
        kwargs.setdefault("capacity", self.params.observer_capacity)
        if complete and self.data_endpoint is not None:
            if self._recorder_session is None:
                self._recorder_session = self._stack.enter_context(
                    open_session(self.params, self.bench, mode="client", connect=[self.data_endpoint],
                                 data_path=True))
            return bench_subscriber(self._recorder_session, self.bench)(node, stream, **kwargs)
        kwargs.setdefault("best_effort", True)
        if self._observer_session is None:
            if self.session is None:
                raise RuntimeError("NodeExecutor is not open (use it in a with block)")
            self._observer_session = self._stack.enter_context(open_session(self.params, self.bench, mode="client"))
        return bench_subscriber(self._observer_session, self.bench)(node, stream, **kwargs)

    # -------------------------------------------------------------- BenchClient
    def call(self, name: str, command: str, payload: Mapping[str, Any], timeout_s: float, run_id: str) -> Any:
        """A command's result, watching liveliness while it waits: a node lost meanwhile raises
        :class:`RunIncomplete` at once instead of after ``timeout_s``."""
        return self.call_each((name,), command, payload, timeout_s, run_id)[name]

    def call_each(self, names: Sequence[str], command: str, payload: Mapping[str, Any], timeout_s: float,
                  run_id: str) -> dict[str, Any]:
        """:meth:`call` on each of ``names`` at once (all queries sent, then their replies taken as they
        come): the nodes work on the command side by side. Once every node has answered (or its query
        has ended), the first failure in ``names`` order raises (CommandError naming its node), so the
        error does not depend on which node answered first."""
        body = json.dumps(dict(payload))
        t0 = time.monotonic()
        pending = {name: self.session.get(keys.command(self.bench, name, command), payload=body, timeout=timeout_s)
                   for name in names}
        out: dict[str, Any] = {}
        failed: dict[str, CommandError] = {}
        ended = False
        while True:
            for name, replies in pending.items():
                if name in out or name in failed:
                    continue
                what = f"command {command!r} on node {name!r} of bench {self.bench!r}"
                try:
                    reply = replies.try_recv()
                except zenoh.ZError:  # the query ended without a reply
                    failed[name] = CommandError(f"{what}: no reply (the query ended after "
                                                f"{time.monotonic() - t0:.1f} s of {timeout_s} s; is the node running?)")
                    ended = True
                    continue
                if reply is None:
                    continue
                try:
                    self.check_replier(name, reply, what)
                    out[name] = decode_zenoh_reply(reply, what)
                except CommandError as exc:
                    failed[name] = exc
            if len(out) + len(failed) == len(pending):
                break
            self.check_alive(run_id)
            time.sleep(self.params.call_poll_s)
        if ended:
            # Early, a query ends because the node or the router went: name that, not the query.
            deadline = time.monotonic() + 2 * self.params.link_settle_s
            while time.monotonic() < deadline:
                self.check_alive(run_id)
                time.sleep(self.params.call_poll_s)
        for name in names:
            if name in failed:
                raise failed[name]
        return out

    def check_replier(self, name: str, reply: zenoh.Reply, what: str) -> None:
        """CommandError unless ``reply`` comes from node ``name``'s own session (the zenoh id the launcher
        gave it): a reply from any other session (one that captured the command) is refused."""
        zid = self.launcher.zids.get(name) if self.launcher is not None else None
        if not zid:
            return
        got = reply.replier_id
        if got is None or str(got.zid) != zid:
            raise CommandError(f"{what}: reply from a foreign session {got.zid if got else '?'}, not node "
                               f"{name}'s {zid}; refused")

    def drive(self, progress: Progress | None) -> None:
        """The controller node starts the run by itself once started (its lead frames)."""

    def result_bytes(self, run_id: str, part: str = "spectrum") -> bytes:
        key = keys.stream(self.bench, "estimator", RESULT_STREAM)
        query = {"run_id": run_id, **({"part": part} if part != "spectrum" else {})}
        replies = list(self.session.get(key, payload=json.dumps(query), timeout=self.params.result_timeout_s))
        if not replies:
            raise RuntimeError(f"no reply on {key} within {self.params.result_timeout_s} s")
        r = replies[0]
        if r.ok is None:
            decode_zenoh_reply(r, f"query {key}")  # raises CommandError naming the cause
        return r.ok.payload.to_bytes()

    def check_alive(self, run_id: str) -> None:
        """:class:`NodeFault` naming the process that failed first and how (module docstring)."""
        fault = self.fault()
        if fault is None:
            return
        node, cause, what = fault
        now = time.monotonic()
        message = f"run incomplete: {what} (run {run_id})"
        if self._reported is None or self._reported.node != node:
            log.error("%s", message)  # now, before the teardown of the bench
        self._reported = NodeFault(message, node, cause, now)
        raise self._reported

    def _proc(self, name: str) -> NodeProcess | None:
        if self.launcher is None:
            return None
        procs = [p for p in self.launcher.processes if p.name == name]
        return procs[-1] if procs else None

    def _hung_for(self, name: str) -> float | None:
        """How long the heartbeat of a node that is still running has been missing, past
        ``[transport] hung_after_s`` (else None)."""
        last = self.heartbeats.last(name) if self.heartbeats is not None else None
        if last is None:
            return None
        age = time.monotonic() - last
        if age <= self.params.hung_after_s:
            return None
        p = self._proc(name)
        if p is not None and p.proc.poll() is not None:
            return None
        stopped = p is not None and p.stopped()
        return age if stopped or age > self.params.silent_after_s else None

    def fault(self) -> tuple[str, str, str] | None:
        """``(node, cause, description)`` of the process that failed first, or None while all are well."""
        now = time.monotonic()
        alive = self.watcher.alive() if self.watcher is not None else set()
        found: list[tuple[float, int, str, str, str]] = []  # (when, order, node, cause, description)
        for order, name in enumerate((keys.ROUTER_NODE, *NODE_NAMES)):
            who = "router" if name == keys.ROUTER_NODE else f"node {name}"
            p = self._proc(name)
            pid = f"process {p.proc.pid}" if p is not None else ""
            gone = keys.alive(self.bench, name) not in alive
            if p is not None and p.proc.poll() is not None:
                found.append((self._gone_at.get(name, now), order, name, "killed",
                              f"{who} {exit_cause(p.proc.returncode)} ({pid})"))
            elif gone:
                t_gone = self._gone_at.get(name, now)
                if now - t_gone < self.params.link_settle_s:
                    continue  # judged in a moment: exit or router
                if p is None:
                    found.append((t_gone, order, name, "lost", f"{who} lost (its liveliness token went)"))
                elif name == keys.ROUTER_NODE:
                    found.append((t_gone, order, name, "link lost",
                                  f"router link lost: this client lost the router ({pid} still running)"))
                else:
                    found.append((t_gone, order, name, "link lost",
                                  f"{who} lost its link to the router ({pid} still running)"))
            else:
                age = self._hung_for(name)
                if age is not None:
                    stopped = p is not None and p.stopped()
                    found.append((now - age, order, name, "hung",
                                  f"{who} hung: no heartbeat for {age:.1f} s"
                                  f" ({pid}{' is stopped' if stopped else ' still running'})"
                                  if p is not None else f"{who} hung: no heartbeat for {age:.1f} s"))
        if not found:
            return None
        router = [f for f in found if f[2] == keys.ROUTER_NODE]
        # The router's failure silences every node: it is the cause, whatever was seen first.
        pick = router[0] if router else min(found, key=lambda f: (f[0], f[1]))
        return pick[2], pick[3], pick[4]

    def run_statuses(self) -> dict[str, dict[str, Any] | None]:
        """``cmd/run_status`` of every node, queried at once (a congested router delays all replies alike);
        None for a node that did not answer this round (liveliness decides whether it is gone)."""
        pending = {name: self.session.get(keys.command(self.bench, name, "run_status"), payload="{}",
                                          timeout=self.params.run_status_timeout_s) for name in NODE_NAMES}
        out: dict[str, dict[str, Any] | None] = {}
        for name, replies in pending.items():
            out[name] = None
            for reply in replies:
                if reply.ok is not None:
                    try:
                        out[name] = decode_zenoh_reply(reply, f"run_status of node {name!r}")["run"]
                    except (CommandError, KeyError, TypeError):
                        pass
        return out

    def abort_all(self, run_id: str, reason: str) -> None:
        if self.session is None:
            return
        for name in NODE_NAMES:
            p = self._proc(name)
            if name in self._missing() or self._hung_for(name) is not None or (p is not None and p.proc.poll() is not None):
                continue
            try:
                call(self.session, self.bench, name, "abort_run", {"run_id": run_id, "reason": reason[:500]},
                     timeout_s=self.params.abort_timeout_s)
            except CommandError:
                pass
