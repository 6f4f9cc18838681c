"""Faults of the node processes during runs: killed and hung nodes, stalled consumers, gaps, bench tap.

The bench here runs with ``--realtime`` (the platform paced at the sample clock), so a run lasts at least
its duration. A fault is injected once the run is seen streaming, into a run long enough (LONG_S) that it
cannot end first; the tests check which node is reported and why, not how fast: the detection times are
measured by ``benchmarks/bench_faults.py``.
"""

import signal
import threading
import time
import uuid

import click
import numpy as np
import pytest
from click.testing import CliRunner

from bench.lab.executor import run_in_process
from bench.runs.programs import run_program
from bench.runs.setup import run_setup, campaign_runs, lab_setup, make_platform_stage
from bench.cli.nodes import register
from bench.config import dumps
from bench.lab.node_executor import NodeExecutor, RunIncomplete
from bench.nodes.common import start_run_payload
from bench.nodes.graph import GRAPH
from bench.transport import keys
from bench.transport.node import call, get_status
from bench.transport.session import open_session
from bench.transport.streams import StreamPublisher
from tests.bench.nodes.test_nodes import assert_same_result, short_cfg, slow_subscriber

PLATFORM_CASING = GRAPH.stream("platform/casing")
HANG_S = 120.0  # hang guard only: no test here asserts a duration
LONG_S = 30.0  # a run that a fault must cut short (realtime: it would last 30 s)


@pytest.fixture(scope="module")
def rt_bench():
    # Table 2 open loop: these tests are about the transport's faults; their run lengths and block
    # counts are the config's (the controlled runs are tested in test_nodes.py and tests/bench/runs).
    # Blocks of 0.1 s: a short run has tens of them, so a stall or a gap falls in the middle of a run.
    cfg = short_cfg(experiments={"table2": {"excitation": "multisine"}, "block_size": 2400})
    setup = lab_setup(cfg)
    # identities=False: the gap test injects the platform stream itself
    with NodeExecutor(cfg, f"tf{uuid.uuid4().hex[:6]}", realtime=True, identities=False) as ex:
        yield ex, setup, {r.name: r for r in campaign_runs(setup)}


def _process(ex, name):
    return [p for p in ex.launcher.processes if p.name == name][-1].proc


def _when_streaming(ex, fault, stop):
    """Apply ``fault()`` once the platform reports its current run running with samples streamed."""
    deadline = time.monotonic() + HANG_S
    while not stop.is_set():
        run = call(ex.session, ex.bench, "platform", "run_status", timeout_s=HANG_S)["run"]
        if run is not None and run["state"] == "running" and run["samples"] > 0:
            fault()
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return False


def _run_with_fault(ex, spec, fault):
    """Run ``spec`` for LONG_S and apply ``fault()`` while it streams; the RunIncomplete it raised."""
    setup = lab_setup(ex.cfg, duration_s=LONG_S)
    stop, injected = threading.Event(), []
    th = threading.Thread(target=lambda: injected.append(_when_streaming(ex, fault, stop)))
    th.start()
    try:
        with pytest.raises(RunIncomplete) as info:
            ex(setup, spec)
    finally:
        stop.set()
        th.join(HANG_S)
    assert injected == [True], "the fault was never injected"
    return info.value


def test_killed_node_ends_the_run_and_the_next_run_succeeds(rt_bench):
    ex, setup, runs = rt_bench
    meter = _process(ex, "meter")
    out = _run_with_fault(ex, runs["table2_3"], meter.kill)
    assert "run incomplete: node meter killed by SIGKILL" in str(out)
    assert out.node == "meter" and out.cause == "killed"
    assert meter.wait(HANG_S) == -signal.SIGKILL
    result = ex(setup, runs["table2_3"])  # the executor starts the meter again
    assert _process(ex, "meter").pid != meter.pid
    assert_same_result(result, run_in_process(setup, runs["table2_3"]))


def test_hung_node_is_named_by_the_heartbeat_watchdog_and_the_next_run_succeeds(rt_bench):
    ex, setup, runs = rt_bench
    est = _process(ex, "estimator")
    try:
        out = _run_with_fault(ex, runs["single_theta_z"], lambda: est.send_signal(signal.SIGSTOP))
    finally:
        est.send_signal(signal.SIGCONT)
    assert "run incomplete: node estimator hung: no heartbeat for" in str(out) and "is stopped" in str(out)
    assert out.node == "estimator" and out.cause == "hung"
    result = ex(setup, runs["single_theta_z"])  # it resumed and reconnected (or was restarted)
    assert_same_result(result, run_in_process(setup, runs["single_theta_z"]))


def test_observer_stalled_for_1_6_s_loses_blocks_but_the_run_is_unharmed(rt_bench):
    ex, setup, runs = rt_bench
    got = []
    # An outside observer gets the best-effort copy (DROP): what does not fit the buffers while it
    # stalls is dropped for it (a gap it reports when later blocks come). The nodes' data path does not
    # notice, and the observer does not lose its link (10 s lease).
    before = {n: get_status(ex.session, ex.bench, n, timeout_s=HANG_S)["subscribers"] for n in ("meter", "estimator")}
    n_blocks = -(-int(round(run_setup(setup, runs["table2_2"]).duration_s * setup.fs_hz)) // setup.block_size)
    with slow_subscriber(ex, got, stall_at=3, stall_s=1.6) as sub:
        result = ex(setup, runs["table2_2"])
        deadline = time.monotonic() + HANG_S
        while got[-1:] != [n_blocks - 1]:  # the last block may still be on its way when the run is done
            assert time.monotonic() < deadline, f"the consumer got blocks up to {got[-1:]} of {n_blocks}"
            time.sleep(0.02)
        counters = sub.snapshot()
    # Nothing silently lost: what the observer did not get is counted as missing (up to its last block).
    assert counters.accepted + counters.missing_blocks == got[-1] + 1 and got[0] == 0
    assert counters.rejected_total == 0
    for n, subs in before.items():
        for key, c in get_status(ex.session, ex.bench, n, timeout_s=HANG_S)["subscribers"].items():
            assert c["missing_blocks"] == subs.get(key, {"missing_blocks": 0})["missing_blocks"], (n, key)
    assert_same_result(result, run_in_process(setup, runs["table2_2"]))


def test_gap_on_an_input_ends_the_run_with_an_error_naming_the_stream(rt_bench):
    ex, setup, runs = rt_bench
    spec = runs["table2_1"]
    run_id = f"gap-{uuid.uuid4().hex[:6]}"
    call(ex.session, ex.bench, "meter", "start_run",
         start_run_payload(run_id, dumps(setup.cfg), spec, setup.duration_s, setup.block_size), timeout_s=HANG_S)
    stage = make_platform_stage(setup, spec)
    program = run_program(setup, spec, int(round(setup.duration_s * setup.fs_hz)), setup.block_size)
    key = keys.stream(ex.bench, "platform", "casing")
    with open_session(ex.params, ex.bench, connect=[ex.data_endpoint]) as s:  # into the data path
        pub = StreamPublisher(s, key, PLATFORM_CASING.channels, PLATFORM_CASING.units, setup.fs_hz,
                              meta={"run_id": run_id})
        assert pub.wait_matching(HANG_S), f"the meter never subscribed to {key}"
        for k in range(5):
            out = stage.process(program.drive_ready())
            program.observe(out.leg_acceleration_measured)
            block = out.casing_acceleration
            if k == 2:  # not sent: a gap of one block
                pub.seq += 1
                pub.next_sample += setup.block_size
            else:
                pub.put(block)
        deadline = time.monotonic() + HANG_S
        while (st := call(ex.session, ex.bench, "meter", "run_status", timeout_s=HANG_S)["run"])["state"] in (
                "armed", "running"):  # the blocks may not have arrived yet
            assert time.monotonic() < deadline, f"the meter's run never ended after the gap: {st}"
            time.sleep(0.05)
        pub.close()
    assert st["run_id"] == run_id and st["state"] == "error"
    assert f"meter: gap on {key}: seq 1 -> 3 (1 blocks)" in st["error"]
    assert st["samples"] == 2 * setup.block_size  # nothing after the gap was processed
    assert get_status(ex.session, ex.bench, "meter", timeout_s=HANG_S)["subscribers"][key]["gaps"] >= 1
    # The node stays up; the next run through the executor succeeds.
    assert_same_result(ex(setup, runs["table2_1"]), run_in_process(setup, runs["table2_1"]))


def test_bench_tap_prints_rate_gaps_and_channel_statistics(rt_bench):
    ex, _, runs = rt_bench
    # A 6 s run (60 blocks on meter/sensors); the tap joins once it streams and stops after 10 blocks.
    setup = lab_setup(ex.cfg, duration_s=6.0)
    group = click.Group()
    register(group)
    out, streaming = {}, threading.Event()
    th = threading.Thread(target=lambda: out.setdefault("result", ex(setup, runs["table2_4"])))
    th.start()
    try:
        assert _when_streaming(ex, streaming.set, threading.Event()), "the run never streamed"
        key = keys.stream(ex.bench, "meter", "sensors")
        res = CliRunner().invoke(group, ["tap", key, "--max-blocks", "10", "--duration", str(HANG_S),
                                         "--config", str(ex.config_path)])
    finally:
        th.join(HANG_S)
    assert res.exit_code == 0, res.output
    text = res.output
    assert f"total {key}" in text and "gaps 0" in text and "rejected 0" in text
    assert "s1 [m]: mean" in text and "s2 [m]: mean" in text
    total = text[text.index(f"total {key}"):]
    assert f"(10 blocks, fs {setup.fs_hz:g} Hz)" in total, total
    blocks_s, samples_s = (float(total.split(unit)[0].rsplit(" ", 1)[1]) for unit in (" blocks/s", " samples/s"))
    # The rates are the same count per second: samples/s = blocks/s x block size (to the printed 0.1).
    assert samples_s == pytest.approx(blocks_s * setup.block_size, abs=0.05 * setup.block_size + 0.05), total
    assert np.isfinite(out["result"].estimate.delta_phi_rms_rad)


def test_reproduce_through_failing_nodes_raises_and_writes_no_table(rt_bench, tmp_path, monkeypatch):
    from bench.lab.reproduce import reproduce

    for var in ("HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME"):
        monkeypatch.setenv(var, str(tmp_path / "home" / var.lower()))
    ex, setup, runs = rt_bench
    stop = threading.Event()

    def kill_platform_when_streaming():  # during the first run (single_y)
        while not stop.is_set():
            run = call(ex.session, ex.bench, "platform", "run_status", timeout_s=HANG_S)["run"]
            if run is not None and run["state"] == "running" and run["samples"] > 0:
                _process(ex, "platform").kill()
                return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_platform_when_streaming)
    killer.start()
    try:
        with pytest.raises(RunIncomplete, match="run incomplete: node platform lost"):
            reproduce(ex.cfg, tmp_path / "out", progress=False, bench=ex.bench, launch=False)
    finally:
        stop.set()
        killer.join()
    assert not list((tmp_path / "out").glob("table*")) and not (tmp_path / "out" / "report.md").exists()
