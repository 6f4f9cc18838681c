"""Honest failures: the run's error names the process that failed first and how, within 2 s of the fault
and before the teardown (docs/topics.md, "Failures").

The classification (:meth:`NodeExecutor.fault`) is tested on fakes; the causes that real processes give
(killed, hung, the router killed, a node killed between runs) on a bench of real processes, paced at
the sample clock (``--realtime``) so that a fault lands inside a run.
"""

import logging
import signal
import threading
import time
import uuid

import pytest

from bench.config import load_config
from bench.lab.executor import execute_run
from bench.nodes.graph import GRAPH
from bench.lab.node_executor import NodeExecutor, NodeFault
from bench.transport.params import TransportParams
from bench.runs.setup import campaign_runs, lab_setup
from bench.transport import keys
from tests.bench.nodes.test_nodes import short_cfg

HUNG_AFTER_S = TransportParams.hung_after_s
SILENT_AFTER_S = TransportParams.silent_after_s

DETECT_S = 2.0  # the bound: fault -> error


# ---------------------------------------------------------------------- classification, on fakes
class _Proc:
    def __init__(self, pid, returncode=None):
        self.pid, self.returncode = pid, returncode

    def poll(self):
        return self.returncode


class _NodeProcess:
    def __init__(self, name, pid, returncode=None, stopped=False):
        self.name, self.proc, self._stopped = name, _Proc(pid, returncode), stopped

    def stopped(self):
        return self._stopped


class _Launcher:
    def __init__(self, procs):
        self.processes = procs


class _Watcher:
    def __init__(self, alive):
        self._alive = alive

    def alive(self):
        return set(self._alive)


class _Heartbeats:
    def __init__(self, last):
        self._last = last

    def last(self, node):
        return self._last.get(node)


NAMES = ("router", *GRAPH.node_names)


def _pid(name: str) -> int:
    """The fake process id of ``name`` (as :func:`_executor` numbers them)."""
    return 100 + NAMES.index(name)


def _executor(*, exited=None, stopped=(), gone=None, beats_age=None, launched=True):
    """A NodeExecutor (never opened) over fakes: ``exited`` name -> returncode, ``gone`` name -> seconds
    since its token went, ``beats_age`` name -> age of its last heartbeat [s] (default 0.05)."""
    exited, gone, beats_age = exited or {}, gone or {}, beats_age or {}
    ex = NodeExecutor(load_config(), "fake")
    now = time.monotonic()
    ex.launcher = _Launcher([_NodeProcess(n, 100 + k, exited.get(n), n in stopped) for k, n in enumerate(NAMES)]) \
        if launched else None
    ex.watcher = _Watcher({keys.alive("fake", n) for n in NAMES if n not in gone})
    ex._gone_at = {n: now - s for n, s in gone.items()}
    ex.heartbeats = _Heartbeats({n: now - beats_age.get(n, 0.05) for n in NAMES})
    return ex


def test_all_well_is_no_fault():
    assert _executor().fault() is None


def test_killed_node_is_named_with_its_signal():
    ex = _executor(exited={"meter": -signal.SIGKILL}, gone={"meter": 0.01})
    assert ex.fault() == ("meter", "killed", f"node meter killed by SIGKILL (process {_pid('meter')})")


def test_node_that_exited_is_named_with_its_status():
    assert _executor(exited={"platform": 3}).fault() == ("platform", "killed", "node platform exited with status 3 "
                                                                               f"(process {_pid('platform')})")


def test_stopped_node_is_hung_after_the_heartbeat_timeout():
    assert _executor(beats_age={"estimator": 0.8 * HUNG_AFTER_S}, stopped={"estimator"}).fault() is None
    assert _executor(beats_age={"estimator": 1.3}).fault() is None  # running: busy, not yet hung
    assert _executor(beats_age={"estimator": SILENT_AFTER_S + 0.5}).fault()[:2] == ("estimator", "hung")
    node, cause, what = _executor(beats_age={"estimator": 1.3}, stopped={"estimator"}).fault()
    assert (node, cause) == ("estimator", "hung") and what == "node estimator hung: no heartbeat for 1.3 s " \
                                                              f"(process {_pid('estimator')} is stopped)"


def test_token_gone_with_the_process_running_is_a_lost_link_once_settled():
    assert _executor(gone={"meter": 0.05}).fault() is None  # exit or router may still show
    assert _executor(gone={"meter": 0.5}).fault() == ("meter", "link lost", "node meter lost its link to the "
                                                                            f"router (process {_pid('meter')} still running)")


def test_router_killed_is_named_not_the_nodes_that_went_with_it():
    gone = {n: 0.5 for n in NAMES}
    ex = _executor(exited={"router": -signal.SIGKILL}, gone=gone)
    assert ex.fault() == ("router", "killed", "router killed by SIGKILL (process 100)")
    assert _executor(gone=gone).fault()[:2] == ("router", "link lost")
    ages = {n: 1.5 for n in NAMES}  # a stopped router silences every heartbeat
    assert _executor(beats_age=ages, stopped={"router"}).fault()[:2] == ("router", "hung")


def test_the_node_that_failed_first_is_named():
    # The estimator stopped 1.5 s ago; the meter was killed 0.3 s ago (e.g. by a watchdog of its own).
    ex = _executor(beats_age={"estimator": 1.5}, stopped={"estimator"}, exited={"meter": -9}, gone={"meter": 0.3})
    assert ex.fault()[:2] == ("estimator", "hung")
    ex = _executor(beats_age={"estimator": 1.2}, stopped={"estimator"}, exited={"meter": -9}, gone={"meter": 1.4})
    assert ex.fault()[:2] == ("meter", "killed")


def test_attached_bench_names_a_lost_node():
    assert _executor(gone={"meter": 0.5}, launched=False).fault() == ("meter", "lost", "node meter lost (its "
                                                                                         "liveliness token went)")


# ---------------------------------------------------------------------- real processes
# The bound (fault -> error within 2 s) is a wall-clock property: these tests are slow-marked, so
# that the fast suite waits for events only (the fast suite checks name and cause of each fault in
# tests/bench/nodes/test_nodes_faults.py); benchmarks/failure_latency.py prints the latencies.
pytestmark_real = pytest.mark.slow


@pytest.fixture(scope="module")
def rt_bench():
    cfg = short_cfg()
    setup = lab_setup(cfg)
    with NodeExecutor(cfg, f"tx{uuid.uuid4().hex[:6]}", realtime=True) as ex:
        yield ex, setup, {r.name: r for r in campaign_runs(setup)}


def _process(ex, name):
    return [p for p in ex.launcher.processes if p.name == name][-1].proc


def _fault_during_run(ex, setup, spec, at_s, fault, run=None):
    t = {}

    def inject():
        time.sleep(at_s)
        t["fault"] = time.monotonic()
        fault()

    th = threading.Thread(target=inject)
    th.start()
    try:
        with pytest.raises(NodeFault) as info:
            (run or ex)(setup, spec)
        t["end"] = time.monotonic()
    finally:
        th.join()
    return info.value, t["fault"], t["end"]


@pytestmark_real
def test_hung_node_is_reported_within_2_s_and_logged_before_the_teardown(rt_bench, caplog):
    ex, setup, runs = rt_bench
    est = _process(ex, "estimator")
    caplog.set_level(logging.ERROR, logger="bench.lab.node_executor")
    try:
        err, t_stop, t_end = _fault_during_run(ex, setup, runs["table2_1"], 0.8, lambda: est.send_signal(signal.SIGSTOP))
        wall_stop = time.time() - (time.monotonic() - t_stop)
    finally:
        est.send_signal(signal.SIGCONT)
    assert (err.node, err.cause) == ("estimator", "hung") and "is stopped" in str(err)
    latency = err.detected_at - t_stop
    print(f"hung estimator reported {latency:.2f} s after SIGSTOP")
    assert HUNG_AFTER_S < latency < DETECT_S and t_end - t_stop < DETECT_S
    logged = [r for r in caplog.records if "node estimator hung" in r.getMessage()]
    assert logged and logged[0].created - wall_stop < DETECT_S
    ex(setup, runs["table2_1"])  # it resumed: the next run succeeds


@pytestmark_real
def test_node_killed_between_runs_is_named_at_once(rt_bench):
    ex, setup, runs = rt_bench
    meter = _process(ex, "meter")
    meter.kill()
    meter.wait(5)
    t0 = time.monotonic()
    with pytest.raises(NodeFault, match="node meter killed by SIGKILL") as info:
        execute_run(ex, setup, runs["table2_2"])  # without the executor's restart before each run
    assert time.monotonic() - t0 < DETECT_S and info.value.cause == "killed"
    ex(setup, runs["table2_2"])  # the executor starts it again


@pytestmark_real
def test_killed_node_during_a_run_is_named(rt_bench):
    ex, setup, runs = rt_bench
    plat = _process(ex, "platform")
    err, t_kill, t_end = _fault_during_run(ex, setup, runs["table2_4"], 0.8, plat.kill)
    assert (err.node, err.cause) == ("platform", "killed") and "killed by SIGKILL" in str(err)
    print(f"killed platform reported {err.detected_at - t_kill:.2f} s after SIGKILL")
    assert err.detected_at - t_kill < DETECT_S and t_end - t_kill < DETECT_S


@pytestmark_real
def test_router_killed_is_named_and_a_stopped_node_does_not_delay_the_teardown():
    cfg = short_cfg()
    setup = lab_setup(cfg)
    spec = next(r for r in campaign_runs(setup) if r.name == "table2_3")
    ex = NodeExecutor(cfg, f"tr{uuid.uuid4().hex[:6]}", realtime=True)
    with ex:
        router = _process(ex, keys.ROUTER_NODE)
        err, t_kill, _ = _fault_during_run(ex, setup, spec, 0.8, router.kill)
        assert (err.node, err.cause) == ("router", "killed") and "router killed by SIGKILL" in str(err)
        print(f"killed router reported {err.detected_at - t_kill:.2f} s after SIGKILL")
        assert err.detected_at - t_kill < DETECT_S
        meter = _process(ex, "meter")
        meter.send_signal(signal.SIGSTOP)
        closing = threading.Thread(target=ex.close, args=(False,))
        t_close = time.monotonic()
        closing.start()
        while meter.poll() is None and time.monotonic() - t_close < 10:
            time.sleep(0.01)
        t_dead = time.monotonic()
        closing.join(30)
    # The stopped meter is killed at once, not after SIGINT and SIGTERM grace periods (2 x 3 s).
    assert meter.returncode == -signal.SIGKILL and t_dead - t_close < 1.0
