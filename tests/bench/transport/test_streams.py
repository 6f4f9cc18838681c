"""Sample streams between processes on loopback: order, gaps, malformed blocks, back-pressure, isolation."""

import re
import dataclasses
import subprocess
import threading
import time
import uuid

import numpy as np
import pytest

from bench.transport import keys
from bench.transport.codec import Fault, encode_block
from bench.transport.session import open_session
from bench.transport.streams import StreamPublisher, StreamSubscriber
from bench.transport.testing import demo_argv, loopback_params, router

FS = 1000.0
FREQ = 10.0
HANG_S = 120.0  # hang guard only: no property below is a duration
STALL_AT = 10
BP_BLOCK = 4000  # samples per block: 2 x 4000 float64 = 64 kB
BP_BLOCKS = 2000  # 128 MB in all, beyond the buffers between producer and consumer (tens of MB here)
HELD_QUIET_S = 1.0  # "held": no put returned for this long while the consumer holds its block


@pytest.fixture(scope="module")
def params(loopback):
    return loopback


@pytest.fixture(scope="module")
def session(params, rendezvous):
    with open_session(params, "test") as s:
        yield s


def _run_demo(bench, endpoint, *args):
    return subprocess.Popen(demo_argv(bench, endpoint, "--wait-matching", str(HANG_S), *args), stdout=subprocess.PIPE,
                            text=True)


def _demo_expected(first_sample, n, n_channels=2):
    # bench.transport.demo: channel k carries (k + 1) sin(2 pi f t).
    t = (first_sample + np.arange(n)) / FS
    return np.arange(1, n_channels + 1)[:, None] * np.sin(2 * np.pi * FREQ * t)


def test_publisher_process_to_subscriber_in_order(session, bench, rendezvous):
    got = []
    with StreamSubscriber(session, keys.stream(bench, "demo", "signal"), expected_channels=["a", "b"],
                          expected_fs=FS, on_block=got.append, capacity=16) as sub:
        proc = _run_demo(bench, rendezvous, "--blocks", "200", "--block", "50")
        assert proc.wait(HANG_S) == 0
        assert sub.wait_for(200, HANG_S)
        counters = sub.snapshot()
    assert [b.seq for b in got] == list(range(200))
    assert [b.first_sample for b in got] == list(range(0, 200 * 50, 50))
    for b in got[::37]:
        np.testing.assert_allclose(b.data, _demo_expected(b.first_sample, 50), rtol=0, atol=1e-12)
    assert (counters.accepted, counters.rejected_total, counters.gaps) == (200, 0, 0)
    assert got[0].meta == {"tag": "demo"} and got[0].units == ("1", "1")


def test_gap_detected(session, bench, rendezvous):
    gaps = []
    with StreamSubscriber(session, keys.stream(bench, "demo", "signal"), on_gap=gaps.append) as sub:
        proc = _run_demo(bench, rendezvous, "--blocks", "20", "--block", "10", "--skip-seq", "5",
                         "--skip-seq", "6")
        assert proc.wait(HANG_S) == 0
        assert sub.wait_for(18, HANG_S)
        c = sub.snapshot()
    assert (c.accepted, c.gaps, c.missing_blocks, c.missing_samples) == (18, 1, 2, 20)
    assert (gaps[0].after_seq, gaps[0].seq) == (4, 7)


def test_malformed_blocks_rejected_counted_and_subscriber_keeps_running(params, session, bench):
    key = keys.stream(bench, "fake", "signal")
    accepted, errors = [], []
    expected = {Fault.BAD_MAGIC: 1, Fault.SCHEMA_VERSION: 1, Fault.TRUNCATED: 1, Fault.CHANNEL_COUNT: 1,
                Fault.SAMPLE_RATE: 1, Fault.NON_FINITE: 1, Fault.NON_MONOTONIC: 1}

    def block(seq, first, n_ch=2, fs=FS):
        return encode_block(np.ones((n_ch, 10)), seq=seq, first_sample=first, fs_hz=fs, channels=["a", "b", "c"][:n_ch],
                            units=["1"] * n_ch, stream_id="fake", stream=keys.stream_label(key))

    good0, good1, good2 = block(0, 0), block(1, 10), block(2, 20)
    nan = bytearray(good1)
    nan[-8:] = np.array([np.nan], "<f8").tobytes()
    bad = [b"NOPE" + good1[4:], good1[:4] + b"\x07\x00" + good1[6:], good1[:-1], block(1, 10, n_ch=3),
           block(1, 10, fs=2 * FS), bytes(nan), block(0, 0)]  # the last repeats seq 0: non-monotonic
    with StreamSubscriber(session, key, expected_channels=2, expected_fs=FS, on_block=accepted.append,
                          on_error=lambda k, e: errors.append((k, e.fault))) as sub:
        with open_session(params, bench) as pub_session:
            pub = pub_session.declare_publisher(key)
            deadline = time.monotonic() + HANG_S
            while not pub.matching_status.matching:
                assert time.monotonic() < deadline, "the subscriber never matched the publisher"
                time.sleep(0.01)
            for payload in [good0, *bad, good1, good2]:
                pub.put(payload)
            assert sub.wait_for(3, HANG_S)
            pub.undeclare()
        c = sub.snapshot()
    assert [b.seq for b in accepted] == [0, 1, 2]
    assert c.rejected == expected and c.received == 10 and c.gaps == 0
    assert sorted(f for _, f in errors) == sorted(expected) and {k for k, _ in errors} == {key}


def _demo_timing(stdout):
    m = re.search(r"published (\d+) blocks .* in ([\d.]+) s \(longest put ([\d.]+) s\)", stdout)
    assert m, stdout
    return int(m.group(1)), float(m.group(2)), float(m.group(3))


def _stalled_run(session, bench, rendezvous, stall_s, n_blocks, *demo_args):
    got = []

    def slow(block):
        got.append(block.seq)
        if block.seq == 10:
            time.sleep(stall_s)

    with StreamSubscriber(session, keys.stream(bench, "demo", "signal"), on_block=slow, capacity=4) as sub:
        proc = _run_demo(bench, rendezvous, "--blocks", str(n_blocks), *demo_args)
        out, _ = proc.communicate(timeout=HANG_S)
        assert proc.returncode == 0
        deadline = time.monotonic() + HANG_S
        while (not got or got[-1] != n_blocks - 1) and time.monotonic() < deadline:
            time.sleep(0.02)
        return got, sub.snapshot(), _demo_timing(out)


# Slow-marked: twice on a doubly loaded 2-core machine (two suites at once) the test's own sessions then
# failed to close ("close operation timed out") after the 2000-block backlog drained; the back-pressure
# itself held. Cause not found yet (noted for the next session).
@pytest.mark.slow
def test_stalled_consumer_holds_the_producer_back_and_loses_nothing(bench):
    # The consumer holds block STALL_AT until the test releases it. While it holds, a producer with
    # congestion control BLOCK cannot finish: it stops, held in put() once the buffers between them
    # (zenoh's queues, the router, the kernel's socket buffers) are full. Released, it goes on and every
    # block arrives, in order. Lease and block wait are long here, so the held link stays open for as long
    # as the test holds it, however slow a loaded machine makes the producer.
    params = loopback_params(lease_ms=int(HANG_S * 1000), block_wait_before_close_us=int(HANG_S * 1e6))
    key = keys.stream(bench, "demo", "signal")
    data = np.ones((2, BP_BLOCK))
    stalled, release, done = threading.Event(), threading.Event(), threading.Event()
    got, produced, errors = [], [0], []

    def on_block(block):
        got.append(block.seq)
        if block.seq == STALL_AT:
            stalled.set()
            release.wait(HANG_S)

    def produce(pub):
        try:
            for _ in range(BP_BLOCKS):
                pub.put(data)
                produced[0] += 1
        except Exception as exc:  # reported by the test thread
            errors.append(exc)
        finally:
            done.set()

    with router(params), open_session(params, bench) as sc, open_session(params, bench) as sp:
        with StreamSubscriber(sc, key, on_block=on_block, capacity=4) as sub, \
                StreamPublisher(sp, key, ["a", "b"], ["1", "1"], FS) as pub:
            assert pub.wait_matching(HANG_S), "the subscriber never matched the publisher"
            producer = threading.Thread(target=produce, args=(pub,), daemon=True)
            producer.start()
            try:
                assert stalled.wait(HANG_S), f"block {STALL_AT} never reached the consumer"
                held = _wait_until_held(produced, done)
                assert not done.is_set() and not errors, (
                    f"the producer put all {BP_BLOCKS} blocks while the consumer held block {STALL_AT}: "
                    f"no back-pressure ({errors})")
                assert STALL_AT < held < BP_BLOCKS
            finally:
                release.set()
            producer.join(HANG_S)
            assert done.is_set() and not errors, f"the producer did not finish after the release ({errors})"
            assert sub.wait_for(BP_BLOCKS, HANG_S), f"only {len(got)} of {BP_BLOCKS} blocks arrived"
            c = sub.snapshot()
    assert got == list(range(BP_BLOCKS)) and c.gaps == 0 and c.rejected_total == 0


def _wait_until_held(produced, done):
    """Blocks put when the producer stops making progress (no put returns for HELD_QUIET_S) or finishes.

    Only the moment of the check depends on time: a loaded machine that merely slows the producer makes
    the test look earlier, where the producer is even further from done; it cannot make it fail.
    """
    deadline = time.monotonic() + HANG_S
    last, since = produced[0], time.monotonic()
    while not done.is_set():
        now = time.monotonic()
        assert now < deadline, f"the producer neither stopped nor finished within {HANG_S} s"
        if produced[0] != last:
            last, since = produced[0], now
        elif now - since > HELD_QUIET_S:
            return last
        time.sleep(0.02)
    return produced[0]


@pytest.mark.slow
def test_consumer_stalled_past_the_lease_loses_nothing_silently(params, bench, rendezvous):
    # Observed with zenoh 1.10 in an earlier session: a receive thread blocked longer than the lease made zenoh close
    # the link and the blocks in flight were lost. With the zenoh installed at stop 17 the same 2 s stall
    # of a consumer with a 1 s lease lost nothing (two runs). Either way no block may go missing
    # silently: each is delivered, or counted missing and reported as a gap.
    with open_session(dataclasses.replace(params, lease_ms=1000), "test") as short_lease:
        got, c, _ = _stalled_run(short_lease, bench, rendezvous, 2.0, 500, "--block", "2000", "--rate", "100")
    assert got[-1] == 499
    assert c.accepted + c.missing_blocks == 500  # every block is either delivered or counted missing
    assert (c.missing_blocks > 0) == (c.gaps >= 1)  # a loss is always reported as a gap, never silent


def test_two_benches_on_one_machine_do_not_cross(params, rendezvous):
    # Worst case: both benches even share one router; only the key prefix separates them.
    a, b = f"a{uuid.uuid4().hex[:6]}", f"b{uuid.uuid4().hex[:6]}"
    seen = {a: {}, b: {}}

    def count(name, blk):
        seen[name][blk.key] = seen[name].get(blk.key, 0) + 1

    with open_session(params, a) as sa, open_session(params, b) as sb:
        subs = [StreamSubscriber(s, keys.everything(name), on_block=lambda blk, n=name: count(n, blk))
                for s, name in ((sa, a), (sb, b))]
        procs = [_run_demo(name, rendezvous, "--blocks", "30", "--block", "10") for name in (a, b)]
        for p in procs:
            assert p.wait(HANG_S) == 0
        for s in subs:
            assert s.wait_for(30, HANG_S)
            s.close()
    for n in (a, b):
        # Only the bench's own keys: the demo's stream (every block) and its best-effort monitor copy.
        full = keys.stream(n, "demo", "signal")
        assert seen[n][full] == 30 and set(seen[n]) <= {full, keys.monitor_of(full)}


def test_publisher_validates_blocks(session, bench):
    with StreamPublisher(session, keys.stream(bench, "x", "s"), ["a", "b"], ["V", "V"], FS) as pub:
        with pytest.raises(ValueError, match=r"shape \(2, n\)"):
            pub.put(np.zeros((3, 5)))
        with pytest.raises(ValueError, match="non_finite"):
            pub.put(np.array([[0.0, np.inf], [0.0, 0.0]]))
        assert pub.put(np.zeros((2, 5))) == 0 and pub.next_sample == 5
    with pytest.raises(ValueError, match="fs_hz"):
        StreamPublisher(session, keys.stream(bench, "x", "s"), ["a"], ["V"], -1.0)


def test_monitor_copy_is_decimated_by_absolute_index_and_the_full_rate_stream_still_arrives(params, session, bench):
    decimation, sizes = 4, [7, 10, 3, 24, 1, 1, 2, 13]  # blocks that start anywhere relative to the grid
    key = keys.stream(bench, "mon", "signal")
    full, copy = [], []
    with StreamSubscriber(session, key, expected_channels=["a", "b"], expected_fs=FS, on_block=full.append) as s_full, \
            StreamSubscriber(session, keys.monitor_of(key), expected_channels=["a", "b"], expected_fs=FS / decimation,
                             on_block=copy.append) as s_copy, open_session(params, "test-mon") as pub_session:
        pub = StreamPublisher(pub_session, key, ["a", "b"], ["1", "1"], FS, params=params, monitor=pub_session,
                              monitor_decimation=decimation, monitor_block_samples=3)
        with pub:
            assert pub.wait_matching(HANG_S)
            x = _demo_expected(0, sum(sizes))
            start = 0
            for k, n in enumerate(sizes):
                pub.put(x[:, start:start + n], meta={"last": True} if k == len(sizes) - 1 else None)
                start += n
            kept = x[:, ::decimation]
            assert s_full.wait_for(len(sizes), HANG_S)
            deadline = time.monotonic() + HANG_S
            while sum(b.n_samples for b in copy) < kept.shape[1] and time.monotonic() < deadline:
                time.sleep(0.01)
    np.testing.assert_array_equal(np.concatenate([b.data for b in full], axis=1), x)
    got = np.concatenate([b.data for b in copy], axis=1)
    np.testing.assert_array_equal(got, kept)  # samples 0, 4, 8, ... whatever the block boundaries
    assert [b.seq for b in copy] == list(range(len(copy)))
    assert copy[0].first_sample == 0 and all(b.first_sample == a.end_sample for a, b in zip(copy[:-1], copy[1:], strict=True))
    assert all(b.n_samples >= 3 for b in copy[:-1]) and copy[-1].meta.get("last") is True  # batched; end at once
    assert s_copy.snapshot().gaps == 0 and s_copy.snapshot().rejected_total == 0


def test_monitor_keys_parse():
    key = keys.monitor_stream("b1", "meter", "sensors")
    assert key == "cmfm/b1/meter/monitor/sensors" and keys.monitor_of(keys.stream("b1", "meter", "sensors")) == key
    assert keys.parse(key) == keys.KeyParts("b1", "meter", "monitor", "sensors")
    assert keys.stream_label(key) == "meter/monitor/sensors"
