"""Nodes: status and command queryables, liveliness of killed processes, signals, launcher, bench down."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from bench.transport import keys
from bench.transport.launcher import Launcher, LaunchError, down, launch
from bench.transport.node import CommandError, Node, alive_nodes, all_status, call, get_status
from bench.transport.session import open_session
from bench.transport.testing import demo_argv, loopback_params

HANG_S = 120.0
"""Hang guard only (process start, queries, exits): no test here asserts a duration. The times these
events take are measured by benchmarks/bench_faults.py."""


@pytest.fixture(scope="module")
def params(loopback):
    return loopback


@pytest.fixture(scope="module")
def client(params, rendezvous):
    with open_session(params, "test") as s:
        yield s


def test_status_and_commands_round_trip(params, bench, client):
    with Node(bench, "meter", params, handle_signals=False, status_fn=lambda: {"flow_kg_s": 1.5}) as node:
        node.add_command("scale", lambda p: {"y": 2 * float(p["x"])})
        node.add_command("fail", lambda p: (_ for _ in ()).throw(ValueError("x must be > 0")))
        pub = node.publisher("sensors", ["s1", "s2"], ["V", "V"], 1000.0)
        pub.put([[1.0, 2.0], [3.0, 4.0]])
        node.set_state("running")

        status = get_status(client, bench, "meter", timeout_s=HANG_S)
        assert (status["bench"], status["node"], status["state"], status["pid"]) == (bench, "meter", "running",
                                                                                    os.getpid())
        assert status["flow_kg_s"] == 1.5 and status["commands"] == ["fail", "scale", "shutdown"]
        assert status["publishers"][keys.stream(bench, "meter", "sensors")]["blocks"] == 1
        assert call(client, bench, "meter", "scale", {"x": 21}, timeout_s=HANG_S) == {"y": 42.0}

        with pytest.raises(CommandError, match=r"unknown command 'nope' on node 'meter' \(known: fail, scale"):
            call(client, bench, "meter", "nope", timeout_s=HANG_S)
        with pytest.raises(CommandError, match="ValueError: x must be > 0"):
            call(client, bench, "meter", "fail", timeout_s=HANG_S)
        with pytest.raises(CommandError, match="KeyError"):
            call(client, bench, "meter", "scale", {}, timeout_s=HANG_S)
        replies = list(client.get(keys.command(bench, "meter", "scale"), payload=b"{not json", timeout=HANG_S))
        body = json.loads(replies[0].err.payload.to_bytes())
        assert body["ok"] is False and "payload is not JSON" in body["error"]
        with pytest.raises(CommandError, match="no reply"):
            call(client, bench, "absent", "scale", timeout_s=0.3)
        assert set(all_status(client, bench, timeout_s=HANG_S)) == {"meter"}

        assert call(client, bench, "meter", "shutdown", timeout_s=HANG_S) == {"stopping": True}
        assert node.wait(HANG_S), "the node did not stop after cmd/shutdown"
        assert node.stop_reason == "cmd/shutdown"


def test_killed_node_is_noticed(params, bench):
    events = []
    gone = threading.Event()

    def on_peer(name, alive):
        events.append((name, alive))
        if name == "demo" and not alive:
            gone.set()

    with Node(bench, "watcher", params, handle_signals=False, on_peer=on_peer) as node:
        proc = subprocess.Popen(demo_argv(bench, params.rendezvous, "--rate", "20", "--linger"))
        try:
            assert node.wait_for_peers(["demo"], HANG_S), "the demo node never came up"
            proc.kill()
            assert gone.wait(HANG_S), f"the killed node was never reported gone: {events}"
            assert events[-1] == ("demo", False) and ("demo", True) in events
            assert "demo" not in node.peers()
        finally:
            proc.kill()
            proc.wait()


def _wait_alive(client, bench, name, proc):
    deadline = time.monotonic() + HANG_S
    while name not in alive_nodes(client, bench, timeout_s=HANG_S):
        assert proc.poll() is None, f"{name} exited with status {proc.returncode} before it came up"
        assert time.monotonic() < deadline, f"{name} not alive within {HANG_S} s"
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_a_node_cleanly(params, bench, client, sig):
    proc = subprocess.Popen(demo_argv(bench, params.rendezvous, "--rate", "20", "--linger"),
                            stdout=subprocess.PIPE, text=True)
    try:
        _wait_alive(client, bench, "demo", proc)
        proc.send_signal(sig)
        assert proc.wait(HANG_S) == 0  # left its with blocks: exit status 0, not killed by the signal
        assert "demo: published" in proc.stdout.read()
        assert "demo" not in alive_nodes(client, bench, timeout_s=HANG_S)
    finally:
        proc.kill()
        proc.wait()


def test_node_stops_when_its_launcher_is_gone(params, bench):
    # The "launcher" lives until the test closes its stdin, so it cannot be gone before the node is up.
    launcher = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        with Node(bench, "orphan", params, handle_signals=False, launcher_pid=launcher.pid) as node:
            assert not node.wait(0.1)  # the launcher still runs
            launcher.stdin.close()
            assert launcher.wait(HANG_S) == 0
            assert node.wait(HANG_S), "the node did not stop after its launcher exited"
            assert f"launcher process {launcher.pid} is gone" in node.stop_reason
    finally:
        launcher.kill()
        launcher.wait()


def test_launch_status_and_down(tmp_path, bench):
    params = loopback_params(ready_timeout_s=HANG_S)  # a router of its own, started by the launcher
    argv = demo_argv(bench, params.rendezvous, "--rate", "20", "--linger")
    with launch({"demo": argv}, bench, params=params, log_dir=tmp_path, ready_timeout_s=HANG_S) as bench_procs:
        assert bench_procs.alive() == {"router", "demo"}
        status = bench_procs.status(timeout_s=HANG_S)
        assert status["demo"]["state"] in ("ready", "publishing") and status["router"]["state"] == "routing"
        assert status["router"]["mode"] == "router" and status["demo"]["mode"] == "client"
        assert down(bench, params=params, timeout_s=HANG_S) == {"demo", "router"}
        assert bench_procs.wait(HANG_S), "the bench did not stop after bench down"
        codes = {p.name: p.proc.wait(HANG_S) for p in bench_procs.processes}
    assert codes == {"router": 0, "demo": 0}
    assert "published" in (tmp_path / "demo.log").read_text()
    assert down(bench, params=params, timeout_s=HANG_S) == set()  # nothing left to stop


def test_launch_names_a_node_that_exits(bench):
    params = loopback_params(ready_timeout_s=HANG_S)
    bad = [sys.executable, "-c", "raise SystemExit(3)"]
    with pytest.raises(LaunchError, match="node 'bad' exited with status 3"):
        launch({"bad": bad}, bench, params=params)


def test_launch_names_a_node_that_never_comes_up(bench):
    params = loopback_params(ready_timeout_s=HANG_S)
    sleeper = [sys.executable, "-c", "import time; time.sleep(60)"]
    with Launcher(bench, params) as launcher:
        launcher.start_router()
        proc = launcher.start("sleeper", sleeper)
        with pytest.raises(LaunchError, match=r"node\(s\) sleeper .* not alive after 1.0 s"):
            launcher.wait_ready(["sleeper"], 1.0)
    assert proc.proc.returncode is not None  # stopped with the launcher


def test_second_router_on_a_taken_endpoint_is_an_error(params, rendezvous, bench):
    with Launcher(bench, params) as launcher:  # params.rendezvous is already served by the fixture
        with pytest.raises(LaunchError, match=r"router' exited with status 2.*in use"):
            launcher.start_router()


def test_launcher_sets_fixed_malloc_thresholds_unless_the_environment_does(bench, monkeypatch):
    for name in ("MALLOC_ARENA_MAX", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"):
        monkeypatch.delenv(name, raising=False)
    params = loopback_params(node_malloc_arenas=3, node_malloc_threshold_mib=5)
    env = Launcher(bench, params).env
    assert (env["MALLOC_ARENA_MAX"], env["MALLOC_MMAP_THRESHOLD_"], env["MALLOC_TRIM_THRESHOLD_"]) == \
        ("3", str(5 * 2**20), str(5 * 2**20))
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "1234")
    assert Launcher(bench, params).env["MALLOC_TRIM_THRESHOLD_"] == "1234"
