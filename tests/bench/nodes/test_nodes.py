"""The campaign through the node processes: identical results, malformed input, invalid commands, isolation."""

from dataclasses import replace
import copy
import os
import subprocess
import sys
import threading
import time
import uuid
from functools import partial

import click
import numpy as np
import pytest
from click.testing import CliRunner

from bench.lab.executor import run_in_process
from bench.runs.programs import run_plan
from bench.runs.setup import campaign_runs, lab_setup, run_setup
from bench.cli.nodes import register
from bench.config import ConfigError, dumps, load_config, merge
from bench.lab.node_executor import NodeExecutor, RunIncomplete
from bench.lab.reproduce import reproduce
from bench.nodes.common import start_run_payload
from bench.nodes.graph import GRAPH, Rate
from bench.transport import keys
from bench.transport.codec import Fault, encode_block
from bench.transport.node import CommandError, alive_nodes, call, get_status
from bench.transport.session import open_session
from bench.transport.testing import free_port
from tests.bench.quick import with_quick_drive_on

SHORT = with_quick_drive_on({"experiments": {"duration_s": 2.5, "discard_s": 0.5}})
HANG_S = 120.0
"""Hang guard only (queries, process start and exit): no test here asserts a duration."""


def short_cfg(**extra):
    """The default config with 2.5 s runs and a rendezvous router on a free loopback port.

    The launcher waits up to HANG_S for a node to come up, and a client up to HANG_S for the router (hang
    guards: a loaded machine starts processes slowly; once, at load 17, `bench up` took over the default
    10 s to start its router). The link lease is the default (10 s): hung nodes are found by the
    executor's heartbeat watchdog, not by the lease.
    """
    transport = {"rendezvous": f"tcp/127.0.0.1:{free_port()}", "ready_timeout_s": HANG_S,
                 "connect_timeout_ms": int(HANG_S * 1000)}
    return merge(merge(load_config(), SHORT), {"transport": transport, **extra})


def children() -> set[int]:
    """Pids of this process's live child processes (from /proc)."""
    me, out = os.getpid(), set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = open(f"/proc/{entry}/stat").read()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == me and fields[0] != "Z":
                out.add(int(entry))
    return out


@pytest.fixture(scope="module")
def bench_a():
    cfg = short_cfg()
    setup = lab_setup(cfg)
    # identities=False: the malformed-input test injects blocks itself (a default bench drops them at
    # the router, tests/bench/test_transport_identity.py)
    with NodeExecutor(cfg, f"ta{uuid.uuid4().hex[:6]}", identities=False) as ex:
        yield ex, setup, {r.name: r for r in campaign_runs(setup)}


def assert_same_result(nodes, local):
    """Through the nodes equals in process: to 1e-9 relative, and in fact bit for bit (same arrays, same
    order, same block split into the same library objects)."""
    a, b = nodes.estimate, local.estimate
    np.testing.assert_allclose(a.spectrum.g, b.spectrum.g, rtol=1e-9, atol=0)
    assert np.array_equal(a.spectrum.g, b.spectrum.g) and np.array_equal(a.spectrum.f_hz, b.spectrum.f_hz)
    assert a.spectrum.channels == b.spectrum.channels and a.spectrum.n_averages == b.spectrum.n_averages
    for k in ("delta_phi_mean_rad", "delta_phi_rms_rad", "drive_frequency_hz", "drive_amplitude_m"):
        x, y = getattr(a, k), getattr(b, k)
        assert (np.isnan(x) and np.isnan(y)) or x == pytest.approx(y, rel=1e-9, abs=0), k
        assert np.array_equal(x, y, equal_nan=True), k
    assert a.n_delta_phi == b.n_delta_phi
    assert (nodes.spec, nodes.duration_s, nodes.n_samples) == (local.spec, local.duration_s, local.n_samples)
    assert (nodes.crest_factor is None) == (local.crest_factor is None)
    if local.crest_factor is not None:
        assert np.array_equal(nodes.crest_factor, local.crest_factor)


@pytest.mark.parametrize("name", ["table2_4", "single_y"])
def test_run_through_nodes_equals_in_process(bench_a, name):
    ex, setup, runs = bench_a
    done = []
    result = ex(setup, runs[name], done.append)
    local = run_in_process(setup, runs[name])
    assert_same_result(result, local)
    if name == "table2_4":  # and so the same table, to 1e-9 relative
        from bench.report.tables import table2

        rows = [table2(setup, [r])["experiments"][0] for r in (result, local)]
        for key in ("measured_rms_rad", "model_rms_rad", "a_z_rms_m_s2", "drive_amplitude_m"):
            assert rows[0][key] == pytest.approx(rows[1][key], rel=1e-9, abs=0), key
    planned, _ = run_plan(setup, runs[name])  # table2_4 is controlled: the controller's schedule sets its length
    assert sum(done) == result.n_samples == round(planned.duration_s * setup.fs_hz)
    assert result.n_samples == (60000 if name == "single_y" else 420000)
    assert result.times.excitation_platform > 0 and result.times.meter > 0 and result.times.estimator > 0
    for r in (result, local):  # each stage's thread CPU, a part of its wall time (1 % for the clocks' ticks)
        for k in ("controller", "excitation_platform", "meter", "estimator"):
            assert 0 < getattr(r.cpu, k) <= 1.01 * getattr(r.times, k) + 0.02, k
    if name == "table2_4":
        assert result.estimate.n_delta_phi > 0 and np.isfinite(result.estimate.delta_phi_rms_rad)
    else:
        assert result.estimate.n_delta_phi == 0  # drive off: no Delta-phi, as in process


def _fake_block(layout, fs, seq=0, n=10, n_ch=None, value=1.0, stream=None):
    n_ch = len(layout.channels) if n_ch is None else n_ch
    channels = list(layout.channels) + [f"x{k}" for k in range(n_ch - len(layout.channels))]
    return encode_block(np.full((n_ch, n), value), seq=seq, first_sample=seq * n, fs_hz=fs,
                        channels=channels[:n_ch], units=["1"] * n_ch, stream_id=f"fake-{layout.path}",
                        stream=stream or layout.path, meta={"run_id": "not-a-run"})


def _malformed(layout, fs):
    good = _fake_block(layout, fs, seq=1)
    nan = bytearray(good)
    nan[-8:] = np.array([np.nan], "<f8").tobytes()
    return {
        Fault.SCHEMA_VERSION: good[:4] + b"\x01\x00" + good[6:],
        Fault.TRUNCATED: good[:-3],
        Fault.CHANNEL_COUNT: _fake_block(layout, fs, seq=1, n_ch=len(layout.channels) + 1),
        Fault.SAMPLE_RATE: _fake_block(layout, 2 * fs, seq=1),
        Fault.NON_FINITE: bytes(nan),
        Fault.BAD_MAGIC: b"JUNK" + good[4:],
        Fault.WRONG_KEY: _fake_block(layout, fs, seq=1, stream="other/stream"),  # the key-mix
    }


def test_malformed_input_is_rejected_counted_and_the_nodes_keep_running(bench_a):
    ex, setup, runs = bench_a
    rates = ex.rates
    consumers = sorted({c for layout in GRAPH.streams for c in layout.consumers})
    before = {n: get_status(ex.session, ex.bench, n, timeout_s=HANG_S) for n in consumers}
    with open_session(ex.params, ex.bench, connect=[ex.data_endpoint]) as s:  # into the data path
        for layout in (s for s in GRAPH.streams if s.consumers):
            key = keys.stream(ex.bench, layout.node, layout.name)
            fs = rates.of(layout)
            pub = s.declare_publisher(key)
            deadline = time.monotonic() + HANG_S
            while not pub.matching_status.matching:
                assert time.monotonic() < deadline, f"nobody subscribed to {key}"
                time.sleep(0.01)
            bad = _malformed(layout, fs)
            # The good block belongs to no run: it and its repeat (seq 0 again) are ignored before the
            # order check, so a block of another run never advances the stream's tracker.
            for payload in [_fake_block(layout, fs, seq=0), *bad.values(), _fake_block(layout, fs, seq=0)]:
                pub.put(payload)
            pub.undeclare()
            for node in layout.consumers:
                deadline = time.monotonic() + HANG_S
                old = before[node]["subscribers"].get(key, {"received": 0, "rejected": {}})
                while True:
                    sub = get_status(ex.session, ex.bench, node, timeout_s=HANG_S)["subscribers"][key]
                    if sub["received"] - old["received"] == 2 + len(bad):
                        break
                    assert time.monotonic() < deadline, (f"node {node} received {sub['received'] - old['received']} "
                                                         f"of the {1 + len(bad)} payloads on {key}")
                    time.sleep(0.05)
                new_rejects = {f: sub["rejected"].get(f, 0) - old["rejected"].get(f, 0) for f in sub["rejected"]}
                assert {f: c for f, c in new_rejects.items() if c} == dict.fromkeys(bad, 1), (node, key, sub)
    after = {n: get_status(ex.session, ex.bench, n, timeout_s=HANG_S) for n in consumers}
    # The good blocks belong to no run: ignored, never processed (2 per input: the meter's, platform's and
    # controller's one input, 2 x 4 on the estimator's).
    ignored = {n: after[n]["ignored_blocks"] - before[n]["ignored_blocks"] for n in consumers}
    assert ignored == {"controller": 2, "estimator": 8, "meter": 2, "platform": 2}
    # Every node still holds its token, as the launcher's liveliness subscriber sees it (how the executor
    # watches; a one-off liveliness query once came back empty under heavy load while every node had just
    # answered its status query).
    tokens = {keys.alive(ex.bench, n) for n in GRAPH.node_names}
    assert ex.launcher.watcher.wait(lambda seen: tokens <= seen, HANG_S), ex.launcher.watcher.alive()
    result = ex(setup, runs["table2_1"])  # still working
    assert_same_result(result, run_in_process(setup, runs["table2_1"]))


def _with(cfg, section, key, value=None):
    """``cfg`` as TOML with ``section.key`` set to ``value``, or with the line ``key`` added to ``[section]``
    (no client-side validation)."""
    if value is None:
        return dumps(cfg).replace(f"[{section}]\n", f"[{section}]\n{key}\n", 1)
    tree = copy.deepcopy(cfg)
    node = tree
    for part in section.split("."):
        node = node[part]
    node[key] = value
    return dumps(tree)


@pytest.mark.parametrize("change, message", [
    ({"config_toml": ("experiments", "bogus = 1")}, "unknown config key 'experiments.bogus'"),
    ({"duration_s": -1.0}, "duration_s.*must be positive, got -1.0"),
    ({"config_toml": ("excitation.random", "f_high_hz", 13000.0)}, "f_high_hz = 13000.0 Hz is not below Nyquist"),
    ({"spec": {"kind": "bogus"}}, "spec.kind must be one of 'single', 'broadband', 'table2', 'noise_floor', got 'bogus'"),
    ({"spec": {"force_rms": [1.0, 2.0]}}, "spec.force_rms must be null or 6 finite non-negative numbers"),
    ({"block_size": 0}, "block_size must be a positive integer, got 0"),
    ({"run_id": ""}, "run_id must be a string"),
    ({"extra": 1}, "unknown start_run field 'extra'"),
    ({"config_toml": None}, "config_toml must be a string"),
])
def test_bad_start_run_is_refused_with_a_clear_error(bench_a, change, message):
    ex, setup, runs = bench_a
    text = dumps(setup.cfg)
    payload = start_run_payload("bad-run", text, runs["table2_1"], setup.duration_s, setup.block_size)
    for k, v in change.items():
        if k == "config_toml" and v is not None:
            v = _with(setup.cfg, *v)
        payload[k] = {**payload[k], **v} if isinstance(v, dict) else v
    for node in GRAPH.node_names:
        with pytest.raises(CommandError, match=message):
            call(ex.session, ex.bench, node, "start_run", payload, timeout_s=HANG_S)
    # Still up: every node answers its status (a liveliness query can miss tokens under load).
    for node in GRAPH.node_names:
        assert get_status(ex.session, ex.bench, node, timeout_s=HANG_S)["node"] == node


def test_a_run_at_another_sample_rate_than_the_nodes_is_refused(bench_a):
    ex, setup, runs = bench_a
    cfg = merge(setup.cfg, {"experiments": {"fs_hz": 48000.0}})
    with pytest.raises(RunIncomplete, match=r"run table2_1 not started: .*node 'estimator'.*experiments.fs_hz = "
                                            r"48000.0.*differ from this node's \(24000.0"):
        ex(lab_setup(cfg), runs["table2_1"])


@pytest.mark.parametrize("override, message", [
    ({"experiments": {"duration_s": -2.0}}, "duration_s .*must be positive, got -2.0"),
    ({"experiments": {"single_direction": {"directions": ["y", "w", "theta_z"]}}}, r"experiments.single_direction.directions must be among x, y, z.*got \('y', 'w'"),
    ({"experiments": {"fs_hz": 1000.0}}, "not below Nyquist"),
])
def test_invalid_config_fails_before_any_process_starts(tmp_path, override, message):
    before = children()
    with pytest.raises(ConfigError, match=message):
        reproduce(merge(short_cfg(), override), tmp_path / "out", progress=False)
    assert children() <= before
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigError, match="unknown config key 'experiments.bogus'"):
        merge(short_cfg(), {"experiments": {"bogus": 1}})


def test_bench_up_rejects_a_bad_config_and_starts_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[experiments]\nbogus = 1\n")
    group = click.Group()
    register(group)
    before = children()
    result = CliRunner().invoke(group, ["up", "--bench", "tbad", "--config", str(bad)])
    assert result.exit_code == 2 and "experiments.bogus" in result.output  # a usage error of --config
    assert children() <= before


def slow_subscriber(ex, got, *, every_s=0.0, stall_at=None, stall_s=0.0):
    """An outside observer of ``platform/casing`` (in this process, on the public router: the best-effort
    copy) that takes ``every_s`` per block, and ``stall_s`` more at block ``stall_at``."""
    def on_block(block):
        got.append(block.seq)
        time.sleep(every_s + (stall_s if block.seq == stall_at else 0.0))

    return ex.subscriber("platform", "casing", on_block=on_block, capacity=2)


def _slow_consumer_run(ex, duration_s: float, every_s: float):
    setup = lab_setup(ex.cfg, duration_s=duration_s)
    spec = next(r for r in campaign_runs(setup) if r.name == "table2_5")
    t0 = time.perf_counter()
    ex(setup, spec)
    free_s = time.perf_counter() - t0
    got = []
    with slow_subscriber(ex, got, every_s=every_s) as sub:
        t0 = time.perf_counter()
        result = ex(setup, spec)
        held_s = time.perf_counter() - t0
        time.sleep(1.0)  # what the observer still has queued
        counters = sub.snapshot()
    # the run's own length (a controlled Table 2 run is as long as the controller's schedule)
    n_blocks = -(-result.n_samples // setup.block_size)
    # The observer gets what it can take; what it missed is counted, never silent.
    assert got and counters.accepted + counters.missing_blocks <= n_blocks
    for node in ("meter", "estimator"):
        for key, c in get_status(ex.session, ex.bench, node, timeout_s=HANG_S)["subscribers"].items():
            assert c["gaps"] == 0, (node, key)
    assert_same_result(result, run_in_process(setup, spec))
    return free_s, held_s, n_blocks


@pytest.mark.slow
def test_slow_observer_costs_the_nodes_nothing(bench_a):
    # An outside observer that takes 20 ms per block: the nodes see no gap and the run's result is
    # unchanged (the node-to-node streams go through the bench's private data router; observers get a
    # best-effort copy on the public router, docs/topics.md "Observers").
    _slow_consumer_run(bench_a[0], duration_s=20.0, every_s=0.02)


@pytest.mark.slow
def test_slow_observer_does_not_slow_the_producer(bench_a):
    # 120 s: 1200 blocks, 140 MB on platform/casing, well beyond the transport's and the kernel's socket
    # buffers. The observer would need 24 s for them; the producer does not wait for it.
    every_s = 0.02
    free_s, held_s, n_blocks = _slow_consumer_run(bench_a[0], duration_s=120.0, every_s=every_s)
    assert held_s < 1.5 * free_s + 1.0, (held_s, free_s)


def test_two_benches_at_once_do_not_cross(bench_a):
    ex_a, setup_a, runs_a = bench_a
    cfg_b = short_cfg()
    setup_b = lab_setup(cfg_b)
    runs_b = {r.name: r for r in campaign_runs(setup_b)}
    with NodeExecutor(cfg_b, f"tb{uuid.uuid4().hex[:6]}") as ex_b:
        base = {ex: {n: get_status(ex.session, ex.bench, n, timeout_s=HANG_S) for n in ("meter", "estimator")} for ex in (ex_a, ex_b)}
        out = {}
        threads = [threading.Thread(target=lambda ex=ex, s=s, spec=spec: out.setdefault(ex.bench, ex(s, spec)))
                   for ex, s, spec in ((ex_a, setup_a, runs_a["table2_2"]), (ex_b, setup_b, runs_b["single_theta_x"]))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(HANG_S)
        assert set(out) == {ex_a.bench, ex_b.bench}
        for ex in (ex_a, ex_b):
            for n in ("meter", "estimator"):
                st = get_status(ex.session, ex.bench, n, timeout_s=HANG_S)
                assert st["ignored_blocks"] == base[ex][n]["ignored_blocks"], (ex.bench, n)  # nothing foreign
                for key in st["subscribers"]:
                    assert keys.bench_of(key) == ex.bench
    assert_same_result(out[ex_a.bench], run_in_process(setup_a, runs_a["table2_2"]))
    assert_same_result(out[ex_b.bench], run_in_process(setup_b, runs_b["single_theta_x"]))


def test_bench_up_and_down(tmp_path):
    cfg = short_cfg()
    path = tmp_path / "cfg.toml"
    path.write_text(dumps({"transport": cfg["transport"], "experiments": SHORT["experiments"]}))
    bench = f"tu{uuid.uuid4().hex[:6]}"
    code = ("import click, sys; from bench.cli.nodes import register; g = click.Group(); register(g); "
            "g.main(sys.argv[1:])")
    up = subprocess.Popen([sys.executable, "-c", code, "up", "--bench", bench, "--config", str(path), "--log-dir",
                           str(tmp_path / "logs")], stdout=subprocess.PIPE, text=True)
    try:
        params_cfg = load_config(path)
        from bench.config import build
        from bench.transport.session import TransportParams

        params = build(TransportParams, params_cfg["transport"], "transport")
        with open_session(params, bench) as s:
            deadline = time.monotonic() + HANG_S
            while alive_nodes(s, bench, timeout_s=HANG_S) != {"router", *GRAPH.node_names}:
                assert up.poll() is None, f"bench up exited with status {up.returncode}"
                assert time.monotonic() < deadline, f"the bench was not up within {HANG_S} s"
                time.sleep(0.1)
        group = click.Group()
        register(group)
        result = CliRunner().invoke(group, ["down", "--bench", bench, "--config", str(path)])
        assert result.exit_code == 0, result.output
        assert "stopped controller, estimator, meter, platform, router" in result.output
        out, _ = up.communicate(timeout=HANG_S)
        assert up.returncode == 0 and f"bench {bench!r} up" in out and f"bench {bench!r} down" in out
    finally:
        up.kill()
        up.wait()


def test_rerun_bridge_records_the_streams_of_a_run(bench_a, tmp_path, monkeypatch):
    import rerun.chunk as rc

    from bench.nodes.rerun_bridge import RerunBridge
    from bench.config import rerun_params

    for var in ("HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME"):
        monkeypatch.setenv(var, str(tmp_path / "home" / var.lower()))
    ex, setup, runs = bench_a
    path = tmp_path / "up.rrd"
    record = partial(ex.subscriber, complete=True)  # as bench reproduce records: on the data path, every block
    spec = replace(runs["table2_1"], excitation="multisine")  # open loop: blocks of block_size
    n_blocks = -(-int(round(run_setup(setup, spec).duration_s * setup.fs_hz)) // setup.block_size)
    with RerunBridge(record, ex.bench, ex.rates, rerun_params(ex.cfg), rrd_path=path, live=False) as bridge:
        ex(setup, spec)
        deadline = time.monotonic() + HANG_S
        # n_blocks on each time stream the graph shows (drive on: all seven, the controller's drive
        # included), and the final PSD (runs shorter than 20 averages)
        n_time = sum(1 for s in GRAPH.streams if s.rerun and s.rate is not Rate.SPECTRUM)
        assert n_time == 7
        want = n_time * n_blocks + 1
        while bridge.blocks < want:
            assert time.monotonic() < deadline, f"the bridge recorded {bridge.blocks} of {want} blocks"
            time.sleep(0.05)
        assert bridge.blocks == want
    entities = {c.entity_path for c in rc.RrdReader(path).stream().to_chunks()}
    for e in ("signals/controller/drive", "signals/legs", "signals/casing/linear", "signals/meter/sensors", "signals/meter/phase",
              "signals/meter/flow", "signals/meter/drive", "signals/meter/casing_accelerometers/linear"):
        assert "/" + e in entities, (e, sorted(entities))
    assert any(e.startswith("/spectra/psd/casing") for e in entities), sorted(entities)
