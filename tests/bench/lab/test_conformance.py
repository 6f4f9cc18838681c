"""The conformance kit: the bench's own nodes pass it, and its stream audit catches what it must."""

import uuid

import numpy as np
import pytest

from bench.lab.conformance import StreamAudit, run_checks
from bench.lab.node_executor import NodeExecutor
from bench.nodes.graph import GRAPH
from bench.transport.codec import decode_block, encode_block
from tests.bench.nodes.test_nodes import short_cfg


@pytest.fixture(scope="module")
def running():
    cfg = short_cfg()
    with NodeExecutor(cfg, f"tc{uuid.uuid4().hex[:6]}") as ex:
        yield ex, cfg


@pytest.mark.parametrize("node", GRAPH.node_names)
def test_the_benchs_own_nodes_conform(running, node):
    ex, cfg = running
    lines = []
    checks = run_checks(cfg, ex.bench, node, out=lines.append)
    assert [c.name for c in checks] == ["alive", "status", "unknown_command", "bad_start_run", "run", "abort_run",
                                        "malformed_input"]
    assert all(c.ok for c in checks), lines
    assert lines == [str(c) for c in checks]


def test_an_unknown_node_is_bad_input(running):
    ex, cfg = running
    with pytest.raises(ValueError, match="no node 'shaker' in the dataflow graph"):
        run_checks(cfg, ex.bench, "shaker")


def _block(stream, seq, first, n=4, fs=24000.0, last=False, units=None, run_id="r"):
    payload = encode_block(np.zeros((len(stream.channels), n)), seq=seq, first_sample=first, fs_hz=fs,
                           channels=stream.channels, units=units or stream.units,
                           meta={"run_id": run_id, **({"last": True} if last else {})})
    return decode_block(payload)


def test_the_stream_audit_names_each_departure_from_the_protocol():
    s = GRAPH.stream("meter/sensors")
    a = StreamAudit(s, 24000.0)
    a.run_id = "r"
    a.on_block(_block(s, 0, 0))
    a.on_block(_block(s, 2, 4))                       # seq 1 missing
    a.on_block(_block(s, 3, 8, units=("V", "V")))      # wrong units
    a.on_block(_block(s, 4, 12, fs=48000.0, last=True))  # wrong rate
    a.on_block(_block(s, 5, 16))                      # after the end
    a.on_block(_block(s, 6, 20, run_id="other"))      # another run: not ours, not counted
    text = " | ".join(a.problems)
    assert "block seq 2 at sample 4, expected seq 1 at 4" in text
    assert "channels/units ('s1', 's2')/('V', 'V'), the graph has ('s1', 's2')/('m', 'm')" in text
    assert "fs 48000.0 Hz, the bench runs at 24000.0 Hz" in text
    assert "block seq 5 after the end-of-run block" in text
    assert a.blocks == 5 and a.samples == 20
