"""Faults of the node processes during runs: killed and hung nodes, stalled consumers, gaps, bench tap.

The bench here runs with ``--realtime`` (the platform paced at the sample clock), so a 2.5 s run lasts
about 2.5 s and a fault can be placed inside it.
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
from bench.runs.setup import campaign_runs, lab_setup, make_platform_stage
from bench.cli.nodes import register
from bench.config import dumps
from bench.lab.node_executor import NodeExecutor, RunIncomplete
from bench.nodes.common import start_run_payload
from bench.nodes.graph import GRAPH
from bench.transport import keys
from bench.transport.node import call, get_status
from bench.transport.session import open_session
from bench.transport.streams import StreamPublisher
from tests.bench.test_nodes import assert_same_result, short_cfg, slow_subscriber

PLATFORM_CASING = GRAPH.stream("platform/casing")
DETECT_S = 2.0  # a lost node must end the run within this [s]


@pytest.fixture(scope="module")
def rt_bench():
    cfg = short_cfg()
    setup = lab_setup(cfg)
    # identities=False: the gap test injects the platform stream itself
    with NodeExecutor(cfg, f"tf{uuid.uuid4().hex[:6]}", realtime=True, identities=False) as ex:
        yield ex, setup, {r.name: r for r in campaign_runs(setup)}


def _process(ex, name):
    return [p for p in ex.launcher.processes if p.name == name][-1].proc


def _run_with_fault(ex, setup, spec, at_s, fault):
    """Run ``spec``; ``at_s`` after the call starts, apply ``fault()`` in a thread. Returns (exception or
    result, time of the fault, time the call returned)."""
    t_fault = []

    def inject():
        time.sleep(at_s)
        t_fault.append(time.monotonic())
        fault()

    th = threading.Thread(target=inject)
    th.start()
    try:
        out = ex(setup, spec)
    except RunIncomplete as exc:
        out = exc
    t_end = time.monotonic()
    th.join()
    return out, t_fault[0], t_end


def test_killed_node_ends_the_run_within_2_s_and_the_next_run_succeeds(rt_bench):
    ex, setup, runs = rt_bench
    meter = _process(ex, "meter")
    out, t_kill, t_end = _run_with_fault(ex, setup, runs["table2_3"], 1.0, meter.kill)
    assert isinstance(out, RunIncomplete), out
    assert "run incomplete: node meter lost" in str(out)
    assert t_end - t_kill < DETECT_S
    assert meter.wait(5) == -signal.SIGKILL
    result = ex(setup, runs["table2_3"])  # the executor starts the meter again
    assert _process(ex, "meter").pid != meter.pid
    assert_same_result(result, run_in_process(setup, runs["table2_3"]))


def test_hung_node_is_lost_after_the_lease_and_the_next_run_succeeds(rt_bench):
    ex, setup, runs = rt_bench
    est = _process(ex, "estimator")
    try:
        out, t_stop, t_end = _run_with_fault(ex, setup, runs["single_theta_z"], 0.8,
                                             lambda: est.send_signal(signal.SIGSTOP))
    finally:
        est.send_signal(signal.SIGCONT)
    assert isinstance(out, RunIncomplete), out
    assert "run incomplete: node estimator lost" in str(out)
    # Lease 1 s (transport.lease_ms) + the watch: within 2 s.
    assert t_end - t_stop < DETECT_S
    result = ex(setup, runs["single_theta_z"])  # it resumed and reconnected (or was restarted)
    assert_same_result(result, run_in_process(setup, runs["single_theta_z"]))


def test_consumer_stalled_past_the_lease_sees_a_gap_and_the_run_is_unharmed(rt_bench):
    ex, setup, runs = rt_bench
    got = []
    # Past the 1 s lease: zenoh closes that consumer's link; it reconnects and, as the run goes on (paced
    # at the sample clock), later blocks reveal the loss.
    with slow_subscriber(ex, got, stall_at=3, stall_s=1.6) as sub:
        result = ex(setup, runs["table2_2"])
        time.sleep(0.5)
        counters = sub.snapshot()
    assert counters.gaps >= 1 and counters.missing_blocks > 0  # reported, not silent
    assert counters.accepted + counters.missing_blocks == 25 and got[-1] == 24
    assert_same_result(result, run_in_process(setup, runs["table2_2"]))


def test_gap_on_an_input_ends_the_run_with_an_error_naming_the_stream(rt_bench):
    ex, setup, runs = rt_bench
    spec = runs["table2_1"]
    run_id = f"gap-{uuid.uuid4().hex[:6]}"
    call(ex.session, ex.bench, "meter", "start_run",
         start_run_payload(run_id, dumps(setup.cfg), spec, setup.duration_s, setup.block_size), timeout_s=30)
    stage, _ = make_platform_stage(setup, spec)
    key = keys.stream(ex.bench, "platform", "casing")
    with open_session(ex.params, ex.bench) as s:
        pub = StreamPublisher(s, key, PLATFORM_CASING.channels, PLATFORM_CASING.units, setup.fs_hz,
                              meta={"run_id": run_id})
        assert pub.wait_matching(5)
        for k in range(5):
            block = stage.process(setup.block_size).casing_acceleration
            if k == 2:  # not sent: a gap of one block
                pub.seq += 1
                pub.next_sample += setup.block_size
            else:
                pub.put(block)
        deadline = time.monotonic() + 5
        while (st := call(ex.session, ex.bench, "meter", "run_status")["run"])["state"] == "running" \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        pub.close()
    assert st["run_id"] == run_id and st["state"] == "error"
    assert f"meter: gap on {key}: seq 1 -> 3 (1 blocks)" in st["error"]
    assert st["samples"] == 2 * setup.block_size  # nothing after the gap was processed
    assert get_status(ex.session, ex.bench, "meter")["subscribers"][key]["gaps"] >= 1
    # The node stays up; the next run through the executor succeeds.
    assert_same_result(ex(setup, runs["table2_1"]), run_in_process(setup, runs["table2_1"]))


def test_bench_tap_prints_rate_gaps_and_channel_statistics(rt_bench):
    ex, setup, runs = rt_bench
    group = click.Group()
    register(group)
    out = {}
    th = threading.Thread(target=lambda: out.setdefault("result", ex(setup, runs["table2_4"])))
    th.start()
    time.sleep(0.5)
    key = keys.stream(ex.bench, "meter", "sensors")
    cfg_path = ex.config_path
    res = CliRunner().invoke(group, ["tap", key, "--duration", "1.5", "--config", str(cfg_path)])
    th.join(30)
    assert res.exit_code == 0, res.output
    text = res.output
    assert f"total {key}" in text and "gaps 0" in text and "rejected 0" in text
    assert "s1 [m]: mean" in text and "s2 [m]: mean" in text
    total = text[text.index(f"total {key}"):]
    rate = float(total.split(" samples/s")[0].rsplit(", ", 1)[1])
    # Paced at the sample clock: ~24 000 samples/s; allow for the tap's start and end inside the run.
    assert 0.5 * setup.fs_hz < rate < 1.2 * setup.fs_hz, total
    assert np.isfinite(out["result"].estimate.delta_phi_rms_rad)


def test_reproduce_through_failing_nodes_raises_and_writes_no_table(rt_bench, tmp_path, monkeypatch):
    from bench.lab.reproduce import reproduce

    for var in ("HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME"):
        monkeypatch.setenv(var, str(tmp_path / "home" / var.lower()))
    ex, setup, runs = rt_bench
    stop = threading.Event()

    def kill_platform_when_streaming():  # during the first run (single_y)
        while not stop.is_set():
            run = call(ex.session, ex.bench, "platform", "run_status")["run"]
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
