"""Configurable caps: run length, block size, channel count; each refused naming the limit."""

import json

import numpy as np
import pytest

from bench.config import load_config, merge
from bench.lab.executor import InProcessExecutor
from bench.nodes.common import setup_payload
from bench.runs.setup import campaign_runs, lab_setup
from bench.transport.codec import Fault, encode_block
from bench.transport.params import TransportParams
from bench.transport.protocol import CommandError
from bench.transport.session import session_config
from bench.transport.streams import BlockReceiver


def _payload(n_channels: int, n_samples: int) -> bytes:
    return encode_block(np.zeros((n_channels, n_samples)), seq=0, first_sample=0, fs_hz=100.0,
                        channels=[f"c{k}" for k in range(n_channels)], units=["m"] * n_channels)


def test_a_block_over_the_size_limit_is_rejected_as_too_large():
    rx = BlockReceiver("cmfm/b/n/s", max_bytes=10_000)
    assert rx.handle("cmfm/b/n/s", _payload(2, 100)) is not None  # 1.6 kB + header
    assert rx.handle("cmfm/b/n/s", _payload(2, 1000)) is None     # 16 kB
    assert rx.status()["rejected"] == {Fault.TOO_LARGE: 1}


def test_a_block_over_the_channel_limit_is_rejected():
    rx = BlockReceiver("cmfm/b/n/s", max_channels=8)
    assert rx.handle("cmfm/b/n/s", _payload(9, 4)) is None
    assert rx.status()["rejected"] == {Fault.CHANNEL_COUNT: 1}


def test_every_session_takes_no_message_above_the_block_limit():
    conf = session_config(TransportParams(max_block_bytes=1_000_000), "b")
    assert json.loads(conf.get_json("transport/link/rx/max_message_size")) == 1_000_000


def test_a_run_longer_than_the_nodes_limit_is_refused_naming_it():
    cfg = merge(load_config(), {"transport": {"max_run_s": 100.0}})
    setup = lab_setup(cfg)
    spec = campaign_runs(setup)[0]
    payload = {**setup_payload("too-long", setup, spec), "duration_s": 1e12}
    with InProcessExecutor(cfg) as ex:
        for node in ("estimator", "meter", "platform"):
            with pytest.raises(CommandError, match=r"duration_s = 1000000000000.0 s is longer than this node accepts "
                                                   r"\(100.0 s, \[transport\] max_run_s\)"):
                ex.hub.call(node, "start_run", payload)
