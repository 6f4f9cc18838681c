"""Run the campaign through the node processes: :class:`NodeExecutor` and :func:`reproduce_through_nodes`.

``NodeExecutor`` is a run executor for :func:`bench.lab.reproduce.reproduce` (same signature as
``bench.runs.setup.run_in_process``). Used as a context manager it starts the rendezvous router and the
three nodes of one bench (``python -m bench.nodes ...`` with the effective config written to a TOML
file, so the nodes use exactly the client's config) and stops them all on exit, error or Ctrl-C. Or it
attaches to a bench already up (``bench up``) with ``launch=False``.

One run (``executor(setup, spec, progress)``):

1. ``cmd/start_run`` to the estimator, the meter, then the platform (the source); a node that refuses
   (bad config or command) raises :class:`RunIncomplete` naming it and its reason;
2. watch: liveliness of every node every :data:`POLL_S` (a killed node is gone within milliseconds, a
   hung one after the link lease, ~1 s), ``cmd/run_status`` every :data:`STATUS_EVERY_S` (a node that
   reports an error, e.g. a gap, ends the run), progress from the estimator's sample count, and a stall
   timeout;
3. check that every stream arrived complete (the platform's, the meter's and the estimator's counters
   against the run's sample count) and fetch the estimator's result (``estimator/result``);
4. return a ``RunResult`` equal to the in-process one (same spec, estimate, duration, sample count,
   crest factor; stage times as measured by the nodes).

On any failure the other nodes' runs are aborted (``cmd/abort_run``) and :class:`RunIncomplete` is
raised, so ``reproduce`` writes no table from partial data. Before the next run, nodes that exited are
started again (and a node whose token stays missing is restarted), so the next run can succeed.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Mapping
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from bench.runs.setup import LabSetup, RunResult, RunSpec, StageTimes, campaign_runs, lab_setup
from bench.config import build, dumps
from bench.errors import RunFailed
from bench.nodes.common import (
    ABORTED,
    DONE,
    ERROR,
    IDLE,
    METER_CASING_ACCELEROMETERS,
    METER_DRIVE,
    METER_PHASE,
    METER_SENSORS,
    NODE_NAMES,
    START_ORDER,
    StreamRates,
    start_run_payload,
)
from bench.nodes.estimator_node import fetch_result
from bench.transport import keys
from bench.transport.launcher import Launcher, LaunchError, launch
from bench.transport.node import CommandError, LivelinessWatcher, call, get_status
from bench.transport.session import TransportParams, open_session

POLL_S = 0.05
"""Liveliness check interval during a run [s] (a lost node is reported within this plus the abort calls)."""
STATUS_EVERY_S = 0.05
"""``cmd/run_status`` interval during a run [s]."""
STATUS_TIMEOUT_S = 0.5
"""Timeout of one ``run_status`` query [s]: short, liveliness is the main watch."""
CALL_POLL_S = 0.01
"""Poll interval for a command's reply while watching liveliness [s]."""
START_TIMEOUT_S = 30.0
"""Timeout of ``cmd/start_run`` [s]: the node builds the run's models while the query waits."""
RESULT_TIMEOUT_S = 30.0
"""Timeout of the ``estimator/result`` query [s] (the matrix's upper triangle, ~9 MB at the defaults)."""
ABORT_TIMEOUT_S = 0.5
"""Timeout of each ``cmd/abort_run`` after a failure [s]."""
STALL_TIMEOUT_S = 30.0
"""Default: a run whose estimator makes no progress for this long is declared stalled [s]."""


class RunIncomplete(RunFailed, RuntimeError):
    """A run through the nodes that did not complete: the message names the node or stream and why."""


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
    stall_timeout_s : float
        A run without estimator progress for this long fails [s].
    """

    def __init__(self, cfg: Mapping[str, Any], bench: str | None = None, *, launch: bool = True,
                 realtime: bool = False, log_dir: str | Path | None = None,
                 stall_timeout_s: float = STALL_TIMEOUT_S):
        self.cfg = cfg
        self.bench = keys.check_name(bench or f"repro-{os.getpid()}", "bench name")
        self.params = build(TransportParams, cfg["transport"], "transport")
        self.rates = StreamRates.from_config(cfg)
        self.launch = launch
        self.realtime = realtime
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.stall_timeout_s = float(stall_timeout_s)
        self.launcher: Launcher | None = None
        self.session = None
        self.watcher: LivelinessWatcher | None = None
        self.config_path: Path | None = None
        self.last_status: dict[str, Any] = {}
        self._stack = ExitStack()
        self._tmp: Path | None = None
        self._toml: tuple[int, str] | None = None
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
            self.session = self._stack.enter_context(open_session(self.params, self.bench, mode="client"))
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
                               config_path=self.config_path, log_dir=logs)
        self.session, self.watcher = self.launcher.session, self.launcher.watcher
        self._wait_idle(NODE_NAMES)

    def _wait_idle(self, names) -> None:
        """Wait until each node reports ``idle``: its token appears when its session opens, a little
        before the node has built its stages and can take a run."""
        deadline = time.monotonic() + self.params.ready_timeout_s
        for name in names:
            while True:
                try:
                    if get_status(self.session, self.bench, name)["state"] == IDLE:
                        break
                except CommandError:
                    pass
                if time.monotonic() > deadline:
                    raise RunIncomplete(f"bench {self.bench!r}: node {name} not idle after "
                                        f"{self.params.ready_timeout_s} s")
                time.sleep(POLL_S)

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
                    time.sleep(POLL_S)
                if name not in self._missing():
                    continue
                p.proc.kill()
                p.proc.wait()
            if p is not None:
                la.processes.remove(p)  # Launcher.start refuses a name it has already started
            la.start(name, self.argv(name))
            restart.append(name)
        if restart:
            try:
                la.wait_ready(restart)
            except LaunchError as exc:
                raise RunIncomplete(f"bench {self.bench!r}: cannot restart {', '.join(restart)}: {exc}") from None
            self._wait_idle(restart)

    def _config_toml(self, cfg: Mapping[str, Any]) -> str:
        if self._toml is None or self._toml[0] != id(cfg):
            self._toml = (id(cfg), dumps(cfg))
        return self._toml[1]

    # -------------------------------------------------------------- one run
    def __call__(self, setup: LabSetup, spec: RunSpec, progress: Callable[[int], None] | None = None) -> RunResult:
        with self._run_lock:  # one run at a time per bench (concurrent callers wait)
            return self._run(setup, spec, progress)

    def _run(self, setup: LabSetup, spec: RunSpec, progress: Callable[[int], None] | None) -> RunResult:
        self.ensure_nodes()
        n_total = int(round(setup.duration_s * setup.fs_hz))
        run_id = f"{spec.name}-{uuid.uuid4().hex[:8]}"
        payload = start_run_payload(run_id, self._config_toml(setup.cfg), spec, setup.duration_s, setup.block_size)
        replies: dict[str, Any] = {}
        try:
            for name in START_ORDER:
                self._check_alive(run_id)
                try:
                    replies[name] = self._call_watched(name, "start_run", payload, START_TIMEOUT_S, run_id)
                except CommandError as exc:
                    raise RunIncomplete(f"run {spec.name} not started: {exc}") from None
            status = self._watch(run_id, n_total, progress)
            self._check_complete(status, spec, setup, n_total)
            try:
                result = fetch_result(self.session, self.bench, run_id, setup.welch, RESULT_TIMEOUT_S)
            except (RuntimeError, ValueError) as exc:
                raise RunIncomplete(f"run incomplete: no result from node estimator: {exc}") from None
        except BaseException as exc:
            self._abort_all(run_id, f"run aborted by the client: {exc}")
            raise
        crest = replies["platform"].get("crest_factor")
        times = StageTimes(excitation_platform=status["platform"]["stage_s"], meter=status["meter"]["stage_s"],
                           estimator=status["estimator"]["stage_s"])
        return RunResult(spec, result, setup.duration_s, n_total, None if crest is None else np.asarray(crest),
                         times)

    def _call_watched(self, name: str, command: str, payload: Mapping[str, Any], timeout_s: float,
                      run_id: str) -> Any:
        """:func:`bench.transport.node.call`, watching liveliness while it waits: a node lost meanwhile
        raises :class:`RunIncomplete` at once instead of after ``timeout_s``."""
        what = f"command {command!r} on node {name!r} of bench {self.bench!r}"
        replies = self.session.get(keys.command(self.bench, name, command), payload=json.dumps(dict(payload)),
                                   timeout=timeout_s)
        while True:
            try:
                reply = replies.try_recv()
            except zenoh.ZError:  # the query ended without a reply
                raise CommandError(f"{what}: no reply within {timeout_s} s (is the node running?)") from None
            if reply is not None:
                break
            self._check_alive(run_id)
            time.sleep(CALL_POLL_S)
        sample = reply.ok if reply.ok is not None else reply.err
        try:
            body = json.loads(sample.payload.to_bytes())
        except ValueError as exc:
            raise CommandError(f"{what}: reply is not JSON: {exc}") from None
        if reply.ok is None or not isinstance(body, dict) or not body.get("ok"):
            raise CommandError(f"{what} failed: {body.get('error', body) if isinstance(body, dict) else body}")
        return body.get("result")

    def _check_alive(self, run_id: str) -> None:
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

    def _run_statuses(self) -> dict[str, dict[str, Any] | None]:
        """``cmd/run_status`` of every node, queried at once (a congested router delays all replies alike);
        None for a node that did not answer this round (liveliness decides whether it is gone)."""
        pending = {name: self.session.get(keys.command(self.bench, name, "run_status"), payload="{}",
                                          timeout=STATUS_TIMEOUT_S) for name in NODE_NAMES}
        out: dict[str, dict[str, Any] | None] = {}
        for name, replies in pending.items():
            out[name] = None
            for reply in replies:
                if reply.ok is not None:
                    try:
                        out[name] = json.loads(reply.ok.payload.to_bytes())["result"]["run"]
                    except (ValueError, KeyError, TypeError):
                        pass
        return out

    def _watch(self, run_id: str, n_total: int, progress: Callable[[int], None] | None) -> dict[str, Any]:
        reported = 0
        last_samples, t_progress = -1, time.monotonic()
        next_status = 0.0
        while True:
            self._check_alive(run_id)
            now = time.monotonic()
            if now >= next_status:
                next_status = now + STATUS_EVERY_S
                runs = self._run_statuses()
                self.last_status = runs
                for name in NODE_NAMES:
                    run = runs[name]
                    if run is None:
                        continue
                    if run["run_id"] != run_id:
                        raise RunIncomplete(f"run incomplete: node {name} lost run {run_id} (it now has "
                                            f"{run['run_id']}; restarted?)")
                    if run["state"] in (ERROR, ABORTED):
                        raise RunIncomplete(f"run incomplete: node {name}: {run['error']}")
                est = runs["estimator"]
                if est is not None:
                    if progress is not None and est["samples"] > reported:
                        progress(est["samples"] - reported)
                        reported = est["samples"]
                    if est["samples"] != last_samples:
                        last_samples, t_progress = est["samples"], now
                if all(r is not None and r["state"] == DONE for r in runs.values()):
                    return runs
                if now - t_progress > self.stall_timeout_s:
                    raise RunIncomplete(f"run incomplete: no progress for {self.stall_timeout_s:g} s; "
                                        f"{self._behind(runs, n_total)}")
            time.sleep(POLL_S)

    @staticmethod
    def _behind(runs: Mapping[str, Any], n_total: int) -> str:
        parts = []
        for name in NODE_NAMES:
            run = runs.get(name)
            if run is None:
                parts.append(f"node {name} does not answer")
            elif run["state"] != DONE:
                parts.append(f"node {name} {run['state']} at sample {run['samples']} of {n_total}")
        est = runs.get("estimator") or {}
        for path, c in (est.get("streams") or {}).items():
            if not c["last"]:
                parts.append(f"{path} delivered {c['samples']} samples to the estimator")
        return "; ".join(parts) or "all nodes done"

    def _check_complete(self, runs: Mapping[str, Any], spec: RunSpec, setup: LabSetup, n_total: int) -> None:
        n_phase = math.ceil(n_total / self.rates.output_decimation)
        problems = []
        plat = runs["platform"]
        n_blocks = math.ceil(n_total / setup.block_size)
        if plat["samples"] != n_total or plat["blocks"] != n_blocks:
            problems.append(f"node platform streamed {plat['samples']} of {n_total} samples in {plat['blocks']} "
                            f"of {n_blocks} blocks")
        meter = runs["meter"]
        want = {METER_SENSORS.name: n_total, METER_CASING_ACCELEROMETERS.name: n_total}
        if spec.drive_on:
            want |= {METER_DRIVE.name: n_total, METER_PHASE.name: n_phase}
        for name, n in want.items():
            got = meter["published"].get(name)
            if got != n:
                problems.append(f"node meter published {got} of {n} samples on meter/{name}")
        est = runs["estimator"]
        for path, c in est["streams"].items():
            n = n_phase if path == METER_PHASE.path else n_total
            if c["samples"] != n or not c["last"]:
                problems.append(f"node estimator received {c['samples']} of {n} samples on {path}"
                                f"{'' if c['last'] else ' (no end-of-run block)'}")
        if est["samples"] != n_total:
            problems.append(f"node estimator processed {est['samples']} of {n_total} samples")
        if problems:
            raise RunIncomplete("run incomplete: " + "; ".join(problems))

    def _abort_all(self, run_id: str, reason: str) -> None:
        if self.session is None:
            return
        for name in NODE_NAMES:
            if name in self._missing():
                continue
            try:
                call(self.session, self.bench, name, "abort_run", {"run_id": run_id, "reason": reason[:500]},
                     timeout_s=ABORT_TIMEOUT_S)
            except CommandError:
                pass


def reproduce_through_nodes(cfg: Mapping[str, Any], out_dir: str | Path, duration_s: float | None = None,
                            block_size: int | None = None, progress: bool = True, rerun_live: bool = False, *,
                            bench: str | None = None, log_dir: str | Path | None = None, realtime: bool = False):
    """``bench reproduce`` through the Zenoh nodes: validate the config, start the bench, run the campaign.

    The config and the campaign are validated in this process before any node starts (a ConfigError
    names the bad value and leaves no process behind). Returns the
    :class:`~bench.lab.reproduce.CampaignOutcome`; raises :class:`RunIncomplete` (no tables written) if a
    run fails.
    """
    from bench.lab.reproduce import reproduce

    campaign_runs(lab_setup(cfg, duration_s, block_size))
    from bench.nodes.rerun_bridge import RerunBridge

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with NodeExecutor(cfg, bench, log_dir=log_dir, realtime=realtime) as executor:
        # One recording for the streams (as a subscriber of the nodes) and the end-of-run spectra.
        with RerunBridge(executor.session, executor.bench, cfg, rrd_path=out / "run.rrd", live=rerun_live) as bridge:
            return reproduce(cfg, out, duration_s, block_size, progress, executor=executor,
                             rerun_live=rerun_live, how="through the Zenoh nodes", recorder=bridge.recorder)
