"""The data path's shared-memory pool: whole blocks, in order, to SHM and plain consumers; bytes when full."""

import logging
import threading

import numpy as np
import pytest
import zenoh

from bench.transport import keys, shm
from bench.transport.session import open_session
from bench.transport.shm import ShmPool
from bench.transport.streams import StreamPublisher, StreamSubscriber
from bench.transport.testing import loopback_params

HANG_S = 60.0  # hang guard only
FS = 1000.0


@pytest.fixture(scope="module")
def data_path():
    """An in-process data router with shared memory, a producer session and two consumer sessions: one
    with shared memory (a node), one without (a plain tool session: the router converts)."""
    params = loopback_params()
    ep = params.rendezvous
    with open_session(params, "t", mode="router", connect=[], listen=[ep], data_path=True), \
            open_session(params, "t", connect=[ep], data_path=True) as producer, \
            open_session(params, "t", connect=[ep], data_path=True) as node, \
            open_session(params, "t", connect=[ep]) as plain:
        yield params, producer, node, plain


def _blocks(n_blocks: int, rng: np.random.Generator) -> list[np.ndarray]:
    # Sizes vary, so the payload lengths do too: a buffer must not come back longer than its block.
    return [rng.standard_normal((3, int(rng.integers(1, 5000)))) for _ in range(n_blocks)]


def _stream(data_path, bench, pool, blocks, hold=None):
    params, producer, node, plain = data_path
    key = keys.stream(bench, "p", "x")
    got = {"node": [], "plain": []}

    def slow(block, _got=got["node"]):
        if hold is not None:
            hold.wait(HANG_S)
        _got.append(block)

    with StreamSubscriber(node, key, on_block=slow, capacity=2, params=params) as a, \
            StreamSubscriber(plain, key, on_block=got["plain"].append, params=params) as b:
        with StreamPublisher(producer, key, ["a", "b", "c"], ["m"] * 3, FS, params=params, shm=pool) as pub:
            assert pub.wait_matching(HANG_S)
            for blk in blocks:
                pub.put(blk)
            if hold is not None:
                hold.set()
            assert a.wait_for(len(blocks), HANG_S) and b.wait_for(len(blocks), HANG_S)
        counters = (a.snapshot(), b.snapshot())
    return got, counters


@pytest.mark.parametrize("pool_bytes", [4 * 2**20, 200_000], ids=["roomy", "tight"])
def test_blocks_arrive_whole_and_in_order_through_shared_memory(data_path, bench, pool_bytes):
    blocks = _blocks(60, np.random.default_rng(7))
    pool = ShmPool(pool_bytes)  # no wait: a full pool sends bytes at once
    hold = threading.Event() if pool_bytes < 2**20 else None  # the tight pool: a consumer holds it full
    got, counters = _stream(data_path, bench, pool, blocks, hold)
    for who in ("node", "plain"):
        assert [b.seq for b in got[who]] == list(range(len(blocks))), who
        for sent, blk in zip(blocks, got[who], strict=True):
            np.testing.assert_array_equal(blk.data, sent)  # bit for bit
    for c in counters:
        assert c.gaps == 0 and c.rejected_total == 0
    assert pool.blocks + pool.fallbacks == len(blocks)
    assert pool.blocks > 0
    if hold is not None:
        assert pool.fallbacks > 0  # the pool ran full while the consumer held it: bytes, still in order


def test_a_block_that_finds_the_pool_full_waits_for_the_consumers_to_release_it(data_path, bench, monkeypatch):
    blocks = _blocks(60, np.random.default_rng(8))
    pool = ShmPool(200_000, wait_s=HANG_S)
    hold = threading.Event()  # the consumer holds the pool full until the producer finds no room
    try_alloc = pool._try_alloc

    def alloc_or_release_the_consumer(n):
        buf = try_alloc(n)
        if buf is None:
            hold.set()
        return buf

    monkeypatch.setattr(pool, "_try_alloc", alloc_or_release_the_consumer)
    got, counters = _stream(data_path, bench, pool, blocks, hold)
    for who in ("node", "plain"):
        assert [b.seq for b in got[who]] == list(range(len(blocks))), who
        for sent, blk in zip(blocks, got[who], strict=True):
            np.testing.assert_array_equal(blk.data, sent)
    assert (pool.blocks, pool.fallbacks) == (len(blocks), 0)
    assert pool.waits > 0  # it did find the pool full


def test_a_block_larger_than_the_pool_goes_as_bytes(data_path, bench):
    blocks = [np.ones((3, 10_000))]  # 240 kB
    pool = ShmPool(100_000)
    got, _ = _stream(data_path, bench, pool, blocks)
    np.testing.assert_array_equal(got["node"][0].data, blocks[0])
    assert (pool.blocks, pool.fallbacks) == (0, 1)


def test_no_pool_means_bytes_and_one_warning(data_path, bench, monkeypatch, caplog):
    def refuse(size):
        raise zenoh.ZError("no /dev/shm here")

    monkeypatch.setattr(shm.zenoh.shm.ShmProvider, "default_backend", refuse)
    pool = ShmPool(2**20, owner="node p")
    with caplog.at_level(logging.WARNING, logger="bench.transport.shm"):
        got, _ = _stream(data_path, bench, pool, _blocks(5, np.random.default_rng(1)))
    assert len(got["node"]) == 5 and (pool.blocks, pool.fallbacks) == (0, 5)
    warnings = [r.getMessage() for r in caplog.records if r.name == "bench.transport.shm"]
    assert len(warnings) == 1 and "node p" in warnings[0] and "no /dev/shm here" in warnings[0]


def test_pool_size_must_be_positive():
    with pytest.raises(ValueError, match="pool size"):
        ShmPool(0)
