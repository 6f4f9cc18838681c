"""The in-memory bus carries the same bytes and applies the same reader's checks as Zenoh."""

import numpy as np
import pytest

from bench.nodes.memory_bus import MemoryHub
from bench.transport.codec import Fault, decode_block, encode_block
from bench.transport.protocol import CommandError


def test_a_block_arrives_as_encoded_and_in_order():
    hub = MemoryHub("t")
    node = hub.node("src")
    got = []
    sub = hub.subscriber("src", "x", expected_channels=["a", "b"], expected_fs=100.0, on_block=got.append)
    pub = node.publisher("x", ("a", "b"), ("m", "m"), 100.0, meta={"run_id": "r1"})
    data = np.arange(8.0).reshape(2, 4)
    pub.put(data)
    pub.put(data + 1, meta={"last": True})
    assert [b.seq for b in got] == [0, 1]
    assert [b.first_sample for b in got] == [0, 4]
    np.testing.assert_array_equal(got[1].data, data + 1)
    assert got[0].meta["run_id"] == "r1" and got[1].meta["last"] is True
    assert sub.status()["accepted"] == 2
    sub.close()
    pub.put(data)  # no subscriber any more: nothing delivered
    assert len(got) == 2


def test_a_block_of_the_wrong_shape_is_rejected_and_counted():
    hub = MemoryHub("t")
    node = hub.node("src")
    got = []
    sub = hub.subscriber("src", "x", expected_channels=3, on_block=got.append)
    node.publisher("x", ("a", "b"), ("m", "m"), 100.0).put(np.zeros((2, 4)))
    assert got == []
    assert sub.status()["rejected"] == {Fault.CHANNEL_COUNT: 1}


def test_commands_go_through_json_and_the_reply_envelope():
    hub = MemoryHub("t")
    node = hub.node("n")
    node.add_command("echo", lambda payload: {"got": payload, "array": np.array([1.5, 2.5])})
    node.add_command("fail", lambda payload: (_ for _ in ()).throw(ValueError("bad value 3")))
    assert hub.call("n", "echo", {"x": 1}) == {"got": {"x": 1}, "array": [1.5, 2.5]}
    with pytest.raises(CommandError, match="command 'fail' on node 'n' of bench 't' failed: ValueError: bad value 3"):
        hub.call("n", "fail")
    with pytest.raises(CommandError, match="unknown command 'nope' on node 'n'"):
        hub.call("n", "nope")
    with pytest.raises(CommandError, match="no node 'm'"):
        hub.call("m", "echo")


def test_a_byte_queryable_returns_its_block():
    hub = MemoryHub("t")
    node = hub.node("n")
    node.add_queryable("result", lambda payload: encode_block(np.ones((1, 3)), seq=0, first_sample=0, fs_hz=10.0,
                                                              channels=["a"], units=["m"],
                                                              meta={"run_id": payload.get("run_id")}))
    block = decode_block(hub.query("n", "result", {"run_id": "r9"}))
    assert block.meta["run_id"] == "r9" and block.n_samples == 3
    with pytest.raises(CommandError, match="no such queryable"):
        hub.query("n", "other")
