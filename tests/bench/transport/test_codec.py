"""Block codec: byte layout, round trip, every fault, order and gap checks."""

import json
import struct

import numpy as np
import pytest

from bench.transport.codec import (
    MAGIC,
    SCHEMA_VERSION,
    BlockEncoder,
    BlockError,
    Fault,
    StreamChecker,
    decode_block,
    encode_block,
)

CH = ("acc_x", "acc_y", "acc_z")
UNITS = ("m/s^2", "m/s^2", "m/s^2")
FS = 24000.0


def _block(seq=0, first=0, n=50, fs=FS, stream_id="s1", data=None, **kw):
    if data is None:
        data = np.random.default_rng(seq).standard_normal((len(CH), n))
    return encode_block(data, seq=seq, first_sample=first, fs_hz=fs, channels=CH, units=UNITS,
                        stream_id=stream_id, **kw)


def _split(buf):
    magic, version, hlen = struct.unpack_from("<4sHI", buf)
    return magic, version, hlen, json.loads(buf[10:10 + hlen]), buf[10 + hlen:]


def test_byte_layout():
    data = np.arange(6.0).reshape(3, 2) * 1.5
    buf = encode_block(data, seq=7, first_sample=14, fs_hz=FS, channels=CH, units=UNITS, stream_id="abc",
                       meta={"run_id": "r1", "tag": "t"})
    magic, version, hlen, header, payload = _split(buf)
    assert magic == b"CMFB" == MAGIC and version == SCHEMA_VERSION == 2
    assert (10 + hlen) % 8 == 0  # payload aligned for zero-copy readers
    assert header == {"seq": 7, "first_sample": 14, "fs_hz": FS, "n_channels": 3, "n_samples": 2, "dtype": "<f8",
                      "channels": list(CH), "units": list(UNITS), "stream_id": "abc", "stream": "", "producer": "",
                      "run_id": "r1", "tag": "t"}
    # C order (n_channels, n_samples), little-endian float64: channel 0's samples first.
    assert payload == struct.pack("<6d", 0.0, 1.5, 3.0, 4.5, 6.0, 7.5)


def test_round_trip():
    data = np.random.default_rng(1).standard_normal((3, 1000)) * 1e3
    b = decode_block(_block(seq=3, first=3000, data=data, meta={"run_id": "r"}), expected_channels=CH,
                     expected_fs=FS, key="cmfm/x/meter/sensors")
    assert (b.seq, b.first_sample, b.fs_hz, b.channels, b.units) == (3, 3000, FS, CH, UNITS)
    # a read-only view of the payload (decoding copies nothing; consumers never change their inputs)
    assert b.data.dtype == np.float64 and b.data.shape == (3, 1000) and not b.data.flags.writeable
    np.testing.assert_array_equal(b.data, data)
    assert b.meta == {"run_id": "r"} and b.stream_id == "s1" and b.key == "cmfm/x/meter/sensors"
    assert b.end_sample == 4000 and b.t0_s == 3000 / FS
    np.testing.assert_array_equal(b.channel("acc_y"), data[1])
    with pytest.raises(ValueError, match="acc_q"):
        b.channel("acc_q")


def _patched(buf, header=None, version=None, payload=None, tail=b""):
    magic, v, hlen, h, p = _split(buf)
    if header is not None:
        h = header(h)
    text = json.dumps(h).encode()
    return struct.pack("<4sHI", magic, v if version is None else version, len(text)) + text + (
        p if payload is None else payload(p)) + tail


def _nan_at(p, k, value):
    a = np.frombuffer(p, "<f8").copy()
    a[k] = value
    return a.tobytes()


GOOD = _block(n=4)
MALFORMED = {
    Fault.BAD_MAGIC: b"XXXX" + GOOD[4:],
    Fault.SCHEMA_VERSION: _patched(GOOD, version=1),
    "truncated prefix": GOOD[:7],
    "truncated header": GOOD[:20],
    Fault.TRUNCATED: GOOD[:-8],
    Fault.BAD_HEADER: GOOD[:10] + b"{" * (len(GOOD) - 10),
    "missing field": _patched(GOOD, header=lambda h: {k: v for k, v in h.items() if k != "seq"}),
    "names vs count": _patched(GOOD, header=lambda h: {**h, "channels": ["a"]}),
    Fault.DTYPE: _patched(GOOD, header=lambda h: {**h, "dtype": "<f4"}),
    Fault.LENGTH: GOOD + b"\0" * 8,
    Fault.NON_FINITE: _patched(GOOD, payload=lambda p: _nan_at(p, 5, np.nan)),
    "inf": _patched(GOOD, payload=lambda p: _nan_at(p, 0, -np.inf)),
}
FAULT_OF = {"truncated prefix": Fault.TRUNCATED, "truncated header": Fault.TRUNCATED,
            "missing field": Fault.BAD_HEADER, "names vs count": Fault.BAD_HEADER, "inf": Fault.NON_FINITE}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_rejected_with_fault(case):
    with pytest.raises(BlockError) as info:
        decode_block(MALFORMED[case])
    assert info.value.fault == FAULT_OF.get(case, case)
    assert isinstance(info.value, ValueError)


def test_expectations():
    buf = _block(n=8)
    with pytest.raises(BlockError, match="3 channels, expected 2") as info:
        decode_block(buf, expected_channels=2)
    assert info.value.fault == Fault.CHANNEL_COUNT
    with pytest.raises(BlockError) as info:
        decode_block(buf, expected_channels=["acc_x", "acc_y", "acc_w"])
    assert info.value.fault == Fault.CHANNEL_NAMES
    with pytest.raises(BlockError, match="expected 48000") as info:
        decode_block(buf, expected_fs=48000.0)
    assert info.value.fault == Fault.SAMPLE_RATE
    decode_block(buf, expected_channels=3, expected_fs=FS * (1 + 1e-12))  # JSON round-off tolerated


def test_encode_rejects_bad_input():
    with pytest.raises(BlockError) as info:
        _block(data=np.array([[0.0, np.nan], [0, 0], [0, 0]]))
    assert info.value.fault == Fault.NON_FINITE
    with pytest.raises(ValueError, match="shape"):
        _block(data=np.zeros(3))
    with pytest.raises(ValueError, match="channels and units"):
        _block(data=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="fs_hz"):
        _block(fs=0.0)
    with pytest.raises(ValueError, match="seq"):
        _block(seq=-1, data=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="core header"):
        _block(meta={"seq": 3})


def _decoded(seq, first, n=10, stream_id="s1"):
    return decode_block(_block(seq=seq, first=first, n=n, stream_id=stream_id))


def test_checker_accepts_contiguous_and_reports_gaps():
    c = StreamChecker("k")
    assert c.check(_decoded(5, 50)) is None  # a stream may be joined at any block
    assert c.check(_decoded(6, 60)) is None
    gap = c.check(_decoded(9, 90))
    assert (gap.after_seq, gap.seq, gap.missing_blocks, gap.missing_samples) == (6, 9, 2, 20)
    gap = c.check(_decoded(10, 130))  # seq contiguous but samples skipped: still a gap
    assert (gap.missing_blocks, gap.missing_samples) == (0, 30)
    assert "gap on k" in str(gap)


@pytest.mark.parametrize("seq, first", [(1, 10), (0, 20), (2, 15)])
def test_checker_rejects_non_monotonic(seq, first):
    c = StreamChecker("k")
    c.check(_decoded(0, 0))
    c.check(_decoded(1, 10))
    with pytest.raises(BlockError) as info:
        c.check(_decoded(seq, first))
    assert info.value.fault == Fault.NON_MONOTONIC
    assert c.check(_decoded(2, 20)) is None  # the rejected block left the state unchanged


def test_checker_restart_is_not_a_gap():
    c = StreamChecker("k")
    c.check(_decoded(0, 0))
    c.check(_decoded(1, 10))
    assert c.check(_decoded(0, 0, stream_id="s2")) is None
    assert c.restarts == 1


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_all_finite_finds_one_bad_sample_and_survives_an_overflowing_sum(bad):
    from bench.transport.codec import all_finite

    x = np.random.default_rng(3).standard_normal((4, 999))
    assert all_finite(x)
    huge = np.full((2, 10), 1e308)  # finite samples whose sum overflows to inf
    assert all_finite(huge)
    for i, j in [(0, 0), (3, 998), (2, 500)]:
        y = x.copy()
        y[i, j] = bad
        assert not all_finite(y)
    y = huge.copy()
    y[1, 3] = bad
    assert not all_finite(y)


def _reference_bytes(data, seq, first, meta, fs_hz, channels, units, stream_id, stream, producer):
    """The documented layout, written out independently of the codec: prefix, the header as one JSON
    object in the documented key order, space padding to a multiple of 8, the samples."""
    header = {"seq": int(seq), "first_sample": int(first), "fs_hz": float(fs_hz), "n_channels": data.shape[0],
              "n_samples": data.shape[1], "dtype": "<f8", "channels": list(channels), "units": list(units),
              "stream_id": stream_id, "stream": stream, "producer": producer, **(meta or {})}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-(10 + len(text)) % 8)
    return struct.pack("<4sHI", MAGIC, SCHEMA_VERSION, len(text)) + text + data.astype("<f8").tobytes()


@pytest.mark.parametrize("case", range(6))
def test_block_encoder_and_encode_block_write_the_documented_bytes(case):
    rng = np.random.default_rng(case)
    n_ch = int(rng.integers(1, 9))
    channels = [f"c{k}\u00b5" if case % 2 else f"ch_{k}" for k in range(n_ch)]
    units = ["m/s^2" if k % 2 else "N m" for k in range(n_ch)]
    const = dict(fs_hz=float(rng.choice([24000.0, 500.0, 1 / 19, 1e-3 * rng.random()])), channels=channels,
                 units=units, stream_id=f"id{case}", stream="platform/casing", producer="zid" * case)
    enc = BlockEncoder(**const)
    for k in range(5):
        data = rng.standard_normal((n_ch, int(rng.integers(1, 3001)))) * 10.0 ** rng.integers(-12, 12)
        meta = [None, {}, {"run_id": "r1"}, {"run_id": "r1", "last": True, "tag": "t\u00e9"},
                {"x": [1.5, 2]}][k]
        seq, first = np.int64(k), int(rng.integers(0, 2**40))
        want = _reference_bytes(data, seq, first, meta, **const)
        assert enc.encode(data, seq=seq, first_sample=first, meta=meta) == want
        assert encode_block(data, seq=seq, first_sample=first, meta=meta, **const) == want
        assert np.array_equal(decode_block(want).data, data)


def test_block_encoder_rejects_what_encode_block_rejects():
    enc = BlockEncoder(fs_hz=FS, channels=CH, units=UNITS)
    with pytest.raises(BlockError, match="channel 'acc_y'") as info:
        enc.encode(np.array([[0.0, 0], [0, np.inf], [0, 0]]), seq=0, first_sample=0)
    assert info.value.fault == Fault.NON_FINITE
    for bad, match in [(dict(data=np.zeros((2, 4))), "channels and units"), (dict(data=np.zeros((3, 0))), "shape"),
                       (dict(seq=-1), "seq"), (dict(first_sample=1.5), "first_sample"),
                       (dict(meta={"stream": "x"}), "core header")]:
        kw = {"data": np.zeros((3, 4)), "seq": 0, "first_sample": 0, **bad}
        with pytest.raises(ValueError, match=match):
            enc.encode(kw.pop("data"), **kw)
    with pytest.raises(ValueError, match="fs_hz"):
        BlockEncoder(fs_hz=float("nan"), channels=CH, units=UNITS)
    with pytest.raises(ValueError, match="unique"):
        BlockEncoder(fs_hz=FS, channels=("a", "a", "b"), units=UNITS)
