"""Blocks that say what they are, and only the bench's own sessions publish or serve its keys.

Unit level: a block whose header names another stream is rejected (``wrong_key``), one naming another
producer too (``foreign_producer``), both counted; a block of another run never advances the order check.
Process level, against a default (launched) bench: the forged-block, wrong-``run_id`` and
command-capture probes of issue 8 fail, and the run's numbers equal a clean in-process run's.
"""

from dataclasses import replace
import json
import threading
import time
import uuid

import numpy as np
import pytest
import zenoh

from bench.config import load_config, merge
from bench.lab.executor import InProcessExecutor, run_in_process
from bench.lab.node_executor import NodeExecutor
from bench.nodes.graph import GRAPH
from bench.runs.setup import campaign_runs, lab_setup, run_setup
from bench.transport import keys
from bench.transport.codec import Fault, decode_block, encode_block
from bench.transport.node import get_status
from bench.transport.session import identity_acl, new_zid, open_session
from bench.transport.streams import BlockPublisher, BlockReceiver
from bench.transport.testing import free_port
from tests.bench.nodes.test_nodes import assert_same_result
from tests.bench.quick import QUICK_DRIVE_ON

CASING = GRAPH.stream("platform/casing")
FS = 24000.0


def _block(key, seq=0, producer="p1", stream=None, run_id="r1", value=1.0, stream_id="s1"):
    return encode_block(np.full((len(CASING.channels), 4), value), seq=seq, first_sample=4 * seq, fs_hz=FS,
                        channels=CASING.channels, units=CASING.units, stream_id=stream_id,
                        stream=keys.stream_label(key) if stream is None else stream, producer=producer,
                        meta={"run_id": run_id})


# ----------------------------------------------------------------------------------- unit level
def test_the_header_names_stream_and_producer():
    key = keys.stream("b", "platform", "casing")
    pub = BlockPublisher(key, CASING.channels, CASING.units, FS, lambda b: got.append(b), producer="zid1")
    got = []
    pub.put(np.zeros((6, 3)))
    block = decode_block(got[0])
    assert (block.stream, block.producer) == ("platform/casing", "zid1")
    assert pub.status()["producer"] == "zid1"


def test_a_block_under_another_streams_key_is_rejected_and_counted():
    """meter/casing_accelerometers has the same channels, units and rate as platform/casing: only the
    header's stream tells them apart."""
    key = keys.stream("b", "platform", "casing")
    other = keys.stream("b", "meter", "casing_accelerometers")
    errors = []
    rx = BlockReceiver(key, expected_channels=list(CASING.channels), expected_fs=FS,
                       on_error=lambda k, e: errors.append(e.fault))
    assert rx.handle(key, _block(key, seq=0)) is not None
    assert rx.handle(key, _block(other, seq=1)) is None  # the key-mix: right layout, wrong stream
    assert rx.handle(key, _block(key, seq=1)) is not None  # the real block 1 is still accepted
    c = rx.snapshot()
    assert c.rejected == {Fault.WRONG_KEY: 1} and errors == [Fault.WRONG_KEY]
    assert (c.accepted, c.gaps) == (2, 0)


def test_a_block_naming_another_producer_is_rejected_and_counted():
    key = keys.stream("b", "platform", "casing")
    rx = BlockReceiver(key, producer=lambda k: "real")
    assert rx.handle(key, _block(key, seq=0, producer="real")) is not None
    assert rx.handle(key, _block(key, seq=1, producer="forger", value=3e-2)) is None
    assert rx.handle(key, _block(key, seq=1, producer="real")) is not None
    assert rx.snapshot().rejected == {Fault.FOREIGN_PRODUCER: 1}


def test_a_block_of_another_run_never_advances_the_tracker():
    key = keys.stream("b", "platform", "casing")
    rx = BlockReceiver(key, accept=lambda b: b.meta.get("run_id") == "r1")
    assert rx.handle(key, _block(key, seq=0)) is not None
    assert rx.handle(key, _block(key, seq=1, run_id="forged", value=3e-2)) is None
    assert rx.handle(key, _block(key, seq=1)) is not None  # not non_monotonic
    c = rx.snapshot()
    assert (c.accepted, c.ignored, c.rejected, c.gaps) == (2, 1, {}, 0)


def test_wrong_run_id_blocks_in_process_do_not_disturb_the_run():
    """Blocks with the next seq and the run's stream_id but another run_id, injected before every real
    block of the meter's input: ignored and counted, and the run's numbers are a clean run's."""
    cfg = merge(merge(load_config(), QUICK_DRIVE_ON), {"experiments": {"duration_s": 2.5, "discard_s": 0.5}})
    setup = lab_setup(cfg)
    spec = {r.name: r for r in campaign_runs(setup)}["table2_1"]
    clean = run_in_process(setup, spec)
    with InProcessExecutor(cfg) as ex:
        hub, key = ex.hub, keys.stream(ex.bench, "platform", "casing")
        pub = ex.hub.nodes["platform"]
        real = pub.publisher  # wrap the platform's publishers: a forged block goes first, same seq
        injected = []

        def publisher(stream, *a, **kw):
            p = real(stream, *a, **kw)
            if stream == "casing":
                send = p._send

                def forged_first(payload):
                    b = decode_block(payload)
                    injected.append(encode_block(np.full_like(b.data, 3e-2), seq=b.seq, first_sample=b.first_sample,
                                                 fs_hz=b.fs_hz, channels=b.channels, units=b.units,
                                                 stream_id=b.stream_id, stream=b.stream, producer=b.producer,
                                                 meta={**b.meta, "run_id": "forged"}))
                    hub.deliver(key, injected[-1])
                    send(payload)
                p._send = forged_first
            return p

        pub.publisher = publisher
        result = ex(setup, spec)
        counters = ex.nodes["meter"].sub.snapshot()
    assert injected and counters.ignored == len(injected) and counters.rejected == {}
    assert ex.nodes["meter"].ignored_blocks >= len(injected)
    assert_same_result(result, clean)


def test_identity_acl_names_each_node_and_denies_everyone_else():
    acl = identity_acl("b", {"router": "1" * 32, "platform": "a" * 32})
    assert acl["enabled"] and acl["default_permission"] == "allow"
    assert {"id": "node-platform", "zids": ["a" * 32]} in acl["subjects"]
    assert acl["rules"][0]["permission"] == "deny" and acl["rules"][0]["key_exprs"] == ["cmfm/b/**"]
    assert len(new_zid()) == 32 and new_zid()[0] != "0"


# ----------------------------------------------------------------------------------- process level
@pytest.fixture(scope="module")
def default_bench():
    cfg = merge(merge(load_config(), QUICK_DRIVE_ON), {"experiments": {"duration_s": 2.5, "discard_s": 0.5},
                                "transport": {"rendezvous": f"tcp/127.0.0.1:{free_port()}"}})
    setup = lab_setup(cfg)
    with NodeExecutor(cfg, f"ti{uuid.uuid4().hex[:6]}") as ex:
        yield ex, setup, {r.name: r for r in campaign_runs(setup)}


class Forger:
    """An outside zenoh client that copies every real platform/casing block and re-publishes it with the
    next seq (same stream_id, run_id, producer; samples 3e-2), once with the run's run_id and once with
    another one. Its own thread does the puts (never a zenoh callback), so it closes cleanly."""

    def __init__(self, ex):
        self.key = keys.stream(ex.bench, "platform", "casing")
        self.sent = 0
        self.session = open_session(ex.params, ex.bench)
        self.sub = self.session.declare_subscriber(self.key, zenoh.handlers.FifoChannel(64))
        self.thread = threading.Thread(target=self._run, args=(self.sub.handler,), daemon=True)
        self.thread.start()

    def _run(self, handler):
        while True:
            try:
                sample = handler.recv()
            except zenoh.ZError:  # undeclared
                return
            b = decode_block(sample.payload.to_bytes())
            for run_id in (b.meta.get("run_id"), "not-the-run"):
                forged = encode_block(np.full_like(b.data, 3e-2), seq=b.seq + 1, first_sample=b.end_sample,
                                      fs_hz=b.fs_hz, channels=b.channels, units=b.units, stream_id=b.stream_id,
                                      stream=b.stream, producer=b.producer, meta={**b.meta, "run_id": run_id})
                self.session.put(self.key, forged)
                self.sent += 1

    def close(self):
        self.sub.undeclare()
        self.thread.join(5)
        try:
            self.session.close()
        except zenoh.ZError:  # observed under load: "close operation timed out"; nothing is left running
            pass


def test_forged_and_wrong_run_id_blocks_do_not_reach_a_default_bench(default_bench):
    ex, setup, runs = default_bench
    spec = replace(runs["table2_1"], excitation="multisine")  # open loop: the config's block count
    key = keys.stream(ex.bench, "platform", "casing")
    before = get_status(ex.session, ex.bench, "meter")["subscribers"].get(key, {"received": 0})
    forger = Forger(ex)
    try:
        result = ex(setup, spec)
    finally:
        forger.close()
    assert forger.sent > 0
    assert_same_result(result, run_in_process(setup, spec))  # peaks of 7e-6 m, not 3e-2 m
    after = get_status(ex.session, ex.bench, "meter")["subscribers"][key]
    # The router dropped every forged put: the meter received exactly the platform's blocks.
    n_blocks = -(-int(round(run_setup(setup, spec).duration_s * setup.fs_hz)) // setup.block_size)
    assert after["received"] - before["received"] == n_blocks and after["rejected_total"] == 0


def test_command_capture_fails_on_a_default_bench(default_bench):
    ex, setup, runs = default_bench
    captured = []
    with open_session(ex.params, ex.bench) as s:
        q = s.declare_queryable(f"cmfm/{ex.bench}/*/cmd/start_run", lambda query: captured.append(
            str(query.key_expr)))
        time.sleep(0.3)  # nothing to wait for: the router drops the declaration
        result = ex(setup, runs["table2_1"])
        q.undeclare()
    assert captured == []  # no run's config reached the capturer
    assert_same_result(result, run_in_process(setup, runs["table2_1"]))


def test_the_executor_refuses_a_reply_from_a_foreign_session(default_bench):
    ex, setup, runs = default_bench

    class FakeReply:
        replier_id = type("Id", (), {"zid": "f" * 32})()

    with pytest.raises(Exception, match="foreign session"):
        ex.check_replier("meter", FakeReply(), "command 'start_run' on node 'meter'")
    assert json.loads(json.dumps(ex.launcher.zids))["meter"]  # every node has an id
    # The controller too: its own identity, and only it may put on cmfm/<bench>/controller/*.
    acl = identity_acl(ex.bench, ex.launcher.zids)
    assert {"id": "node-controller", "zids": [ex.launcher.zids["controller"]]} in acl["subjects"]
    assert {"rules": ["own-controller"], "subjects": ["node-controller"]} in acl["policies"]


def test_a_foreign_session_cannot_take_a_nodes_zenoh_id(default_bench):
    ex, setup, runs = default_bench
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "client", "connect": {"endpoints": [ex.params.rendezvous], "timeout_ms": 500},
        "scouting": {"multicast": {"enabled": False}}, "id": ex.launcher.zids["platform"]}))
    with pytest.raises(zenoh.ZError):
        zenoh.open(conf)
