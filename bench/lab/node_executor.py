"""The bench's node processes on Zenoh as a run executor: :class:`NodeExecutor`.

Used as a context manager it starts the rendezvous router and the bench's nodes (``python -m
bench.nodes ...`` with the effective config written to a TOML file, so the nodes use exactly the
client's config) and stops them all on exit, error or Ctrl-C; or it attaches to a bench already up
(``bench up``) with ``launch=False``. Each run goes through :func:`bench.lab.executor.execute_run`, the
same path as the in-process bench; this module supplies the Zenoh side of it (:class:`BenchClient`):
commands watched for liveliness (a killed node is gone within milliseconds, a hung one after the link
lease, ~1 s), ``cmd/run_status`` rounds, the result query, aborts. Before each run, nodes that exited are
started again (and a node whose token stays missing is restarted), so the next run can succeed.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Mapping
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
from bench.transport.launcher import Launcher, LaunchError, launch
from bench.transport.node import LivelinessWatcher, call, get_status
from bench.transport.protocol import CommandError, RunState, decode_zenoh_reply
from bench.transport.session import TransportParams, open_session, rendezvous_endpoint
from bench.transport.streams import StreamSubscriber, bench_subscriber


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
                 stall_timeout_s: float | None = None):
        self.cfg = cfg
        self.bench = keys.check_name(bench or f"repro-{os.getpid()}", "bench name")
        self.params = build(TransportParams, cfg["transport"], "transport")
        self.rates = stream_rates(cfg)
        self.launch = launch
        self.realtime = realtime
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.stall_timeout_s = self.params.stall_timeout_s if stall_timeout_s is None else float(stall_timeout_s)
        self.poll_s = self.params.run_poll_s
        self.launcher: Launcher | None = None
        self.session = None
        self.watcher: LivelinessWatcher | None = None
        self.config_path: Path | None = None
        self.last_status: dict[str, Any] = {}
        self._stack = ExitStack()
        self._tmp: Path | None = None
        self._run_lock = threading.Lock()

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
            return
        self._tmp = Path(tempfile.mkdtemp(prefix=f"cmfm-{self.bench}-"))
        self.config_path = self._tmp / "config.toml"
        self.config_path.write_text(dumps(self.cfg))
        logs = self.log_dir if self.log_dir is not None else self._tmp / "logs"
        self.launcher = launch({n: self.argv(n) for n in NODE_NAMES}, self.bench, params=self.params,
                               log_dir=logs)
        self.session, self.watcher = self.launcher.session, self.launcher.watcher
        self._wait_idle(NODE_NAMES)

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
        """Stop every process started here (nodes, then the router) and close the session."""
        if self.launcher is not None:
            self.launcher.stop()
            self.launcher = None
        self._stack.close()
        self.session = self.watcher = None
        if self._tmp is not None and clean and self.log_dir is None:
            shutil.rmtree(self._tmp, ignore_errors=True)
        self._tmp = None

    def argv(self, name: str) -> list[str]:
        return node_argv(name, self.bench, self.config_path, self.realtime)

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
            procs = [p for p in la.processes if p.name == name]
            p = procs[-1] if procs else None
            if p is not None and p.proc.poll() is None and name not in self._missing():
                continue
            if p is not None and p.proc.poll() is None:
                # Alive but not visible: give it the lease to come back (a stopped process resumes).
                deadline = time.monotonic() + 2 * self.params.lease_ms / 1000
                while name in self._missing() and p.proc.poll() is None and time.monotonic() < deadline:
                    time.sleep(self.poll_s)
                if name not in self._missing():
                    continue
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

    def subscriber(self, node: str, stream: str, **kwargs: Any) -> StreamSubscriber:
        """An observer's subscription to ``node/stream`` of this bench (e.g. the Rerun bridge)."""
        return bench_subscriber(self.session, self.bench)(node, stream, **kwargs)

    # -------------------------------------------------------------- BenchClient
    def call(self, name: str, command: str, payload: Mapping[str, Any], timeout_s: float, run_id: str) -> Any:
        """A command's result, watching liveliness while it waits: a node lost meanwhile raises
        :class:`RunIncomplete` at once instead of after ``timeout_s``."""
        what = f"command {command!r} on node {name!r} of bench {self.bench!r}"
        replies = self.session.get(keys.command(self.bench, name, command), payload=json.dumps(dict(payload)),
                                   timeout=timeout_s)
        while True:
            try:
                reply = replies.try_recv()
            except zenoh.ZError:  # the query ended without a reply
                raise CommandError(f"{what}: no reply within {timeout_s} s (is the node running?)") from None
            if reply is not None:
                return decode_zenoh_reply(reply, what)
            self.check_alive(run_id)
            time.sleep(self.params.call_poll_s)

    def drive(self, progress: Progress | None) -> None:
        """The platform node streams by itself once started."""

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
        missing = self._missing()
        if missing:
            name = sorted(missing, key=NODE_NAMES.index)[0]
            raise RunIncomplete(f"run incomplete: node {name} lost{self._exit_note(name)} (run {run_id})")

    def _exit_note(self, name: str) -> str:
        if self.launcher is None:
            return ""
        procs = [p for p in self.launcher.processes if p.name == name]
        if procs and procs[-1].proc.poll() is not None:
            return f"; {procs[-1].describe_exit()}"
        return ""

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
            if name in self._missing():
                continue
            try:
                call(self.session, self.bench, name, "abort_run", {"run_id": run_id, "reason": reason[:500]},
                     timeout_s=self.params.abort_timeout_s)
            except CommandError:
                pass
