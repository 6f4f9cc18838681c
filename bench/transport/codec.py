"""Sample blocks on the wire: a small fixed prefix, a JSON header, raw little-endian float64 samples.

Layout of one block (schema version 2; ``docs/topics.md`` has it byte by byte)::

    offset  size  type        field
    0       4     bytes       magic b"CMFB"
    4       2     uint16 LE   schema version (2)
    6       4     uint32 LE   header length H in bytes
    10      H     UTF-8 JSON  header object, padded with spaces so that 10 + H is a multiple of 8
    10+H    8*C*N float64 LE  samples, C order (n_channels, n_samples): channel 0's N samples first

The header holds ``seq``, ``first_sample``, ``fs_hz``, ``n_channels``, ``n_samples``, ``dtype``
(``"<f8"``), ``channels``, ``units``, ``stream_id``, ``stream`` (``"<node>/<name>"``: what the block is),
``producer`` (the zenoh id of the session that made it) and optional extra keys (``run_id``, ``tag``,
...), which decode into :attr:`Block.meta`. Schema 2 added ``stream`` and ``producer``: a block says
what it is, so a reader can reject one that arrives under another stream's key. Decoding validates everything and raises :class:`BlockError`
whose :attr:`~BlockError.fault` names what was wrong; :class:`StreamChecker` checks a sequence of blocks
of one stream (monotonic ``seq`` and ``first_sample``, gaps).
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MAGIC = b"CMFB"
SCHEMA_VERSION = 2
DTYPE = "<f8"
PREFIX = struct.Struct("<4sHI")
"""magic, schema version, header length: 10 bytes, little-endian, no padding."""
PAYLOAD_ALIGN = 8
"""The JSON header is padded with spaces so that the samples start at a multiple of this offset."""
FS_RTOL = 1e-9
"""Relative tolerance of the sample-rate check (JSON writers in other languages may round the float)."""

CORE_FIELDS = ("seq", "first_sample", "fs_hz", "n_channels", "n_samples", "dtype", "channels", "units",
               "stream_id", "stream", "producer")
"""Header keys with a fixed meaning; every other key goes to :attr:`Block.meta`."""


class Fault:
    """The fault codes of :class:`BlockError` (strings, so they serialise to JSON status as is)."""

    BAD_MAGIC = "bad_magic"
    SCHEMA_VERSION = "schema_version"
    TRUNCATED = "truncated"
    BAD_HEADER = "bad_header"
    DTYPE = "dtype"
    LENGTH = "length_mismatch"
    CHANNEL_COUNT = "channel_count"
    CHANNEL_NAMES = "channel_names"
    SAMPLE_RATE = "sample_rate"
    NON_FINITE = "non_finite"
    NON_MONOTONIC = "non_monotonic"
    TOO_LARGE = "too_large"
    WRONG_KEY = "wrong_key"
    """The header's ``stream`` is not the stream of the key the block arrived on."""
    FOREIGN_PRODUCER = "foreign_producer"
    """The header's ``producer`` is not the session known to produce the stream."""
    ALL = ("bad_magic", "schema_version", "truncated", "bad_header", "dtype", "length_mismatch",
           "channel_count", "channel_names", "sample_rate", "non_finite", "non_monotonic", "too_large",
           "wrong_key", "foreign_producer")


class BlockError(ValueError):
    """A malformed or unexpected block; :attr:`fault` is one of :attr:`Fault.ALL`."""

    def __init__(self, fault: str, message: str):
        super().__init__(f"{fault}: {message}")
        self.fault = fault


@dataclass(frozen=True)
class Block:
    """One decoded block of a sample stream.

    Attributes
    ----------
    seq : int
        Block sequence number, +1 per block of the stream (from 0).
    first_sample : int
        Index of the block's first sample since the stream started; sample ``k`` of the block is at
        time ``(first_sample + k) / fs_hz`` of the stream's clock [s].
    fs_hz : float
        Sample rate [Hz].
    channels, units : tuple of str
        Channel names and their units (SI, e.g. ``"m/s^2"``), one per row of ``data``.
    data : np.ndarray
        Samples, float64, shape (n_channels, n_samples); a read-only view of the received payload (copy
        it to change it).
    meta : dict
        Extra header keys (``run_id``, ``tag``, anything else the publisher added).
    stream_id : str
        Random id of the publisher instance: a new id means the stream restarted from ``seq`` 0.
    key : str
        Key expression the block arrived on ("" when decoded outside a subscriber).
    stream : str
        The stream the block says it belongs to (``"<node>/<name>"``, header ``stream``).
    producer : str
        The producer the block names (header ``producer``: a zenoh session id, or the in-process node).
    """

    seq: int
    first_sample: int
    fs_hz: float
    channels: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    stream_id: str = ""
    key: str = ""
    stream: str = ""
    producer: str = ""

    @property
    def n_channels(self) -> int:
        return int(self.data.shape[0])

    @property
    def n_samples(self) -> int:
        return int(self.data.shape[1])

    @property
    def end_sample(self) -> int:
        """Index one past the block's last sample: the next block's expected ``first_sample``."""
        return self.first_sample + self.n_samples

    @property
    def t0_s(self) -> float:
        """Time of the first sample on the stream's clock [s]."""
        return self.first_sample / self.fs_hz

    def channel(self, name: str) -> np.ndarray:
        """The samples of channel ``name`` (ValueError naming the known channels if absent)."""
        try:
            return self.data[self.channels.index(name)]
        except ValueError:
            raise ValueError(f"block has no channel {name!r} (channels: {', '.join(self.channels)})") from None


def _check_names(values: Sequence[str], what: str) -> tuple[str, ...]:
    if isinstance(values, str) or not all(isinstance(v, str) for v in values):
        raise ValueError(f"{what} must be a sequence of strings, got {values!r}")
    return tuple(values)


def _check_int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ValueError(f"{what} must be an integer >= 0, got {value!r}")
    return int(value)


def encode_block(
    data: np.ndarray,
    *,
    seq: int,
    first_sample: int,
    fs_hz: float,
    channels: Sequence[str],
    units: Sequence[str],
    stream_id: str = "",
    stream: str = "",
    producer: str = "",
    meta: Mapping[str, Any] | None = None,
) -> bytes:
    """Serialise one block (layout in the module docstring).

    Parameters
    ----------
    data : array_like, shape (n_channels, n_samples)
        Samples; converted to float64. ``n_samples >= 1``.
    seq, first_sample : int
        Block sequence number and index of the first sample (both >= 0).
    fs_hz : float
        Sample rate [Hz], finite and > 0.
    channels, units : sequence of str
        One unique channel name and one unit per row of ``data``.
    stream_id : str
        Id of the publishing stream instance (see :attr:`Block.stream_id`).
    stream, producer : str
        What the block is (``"<node>/<name>"``, :func:`bench.transport.keys.stream_label` of its key)
        and who made it (the zenoh session id); see :attr:`Block.stream`, :attr:`Block.producer`.
    meta : mapping, optional
        Extra JSON-serialisable header keys (e.g. ``run_id``, ``tag``); must not reuse a core key.

    Raises
    ------
    BlockError
        ``non_finite`` if ``data`` holds NaN or inf.
    ValueError
        for any other invalid argument, naming it.
    """
    return BlockEncoder(fs_hz=fs_hz, channels=channels, units=units, stream_id=stream_id, stream=stream,
                        producer=producer).encode(data, seq=seq, first_sample=first_sample, meta=meta)


class BlockEncoder:
    """:func:`encode_block` for one stream, whose constant fields are checked and serialised once.

    ``encode(data, seq=..., first_sample=..., meta=...)`` is :func:`encode_block` with this encoder's
    ``fs_hz``, ``channels``, ``units``, ``stream_id``, ``stream`` and ``producer``: a publisher encodes
    every block, and the checks of the constants and their JSON were a third of its cost for a
    6 x 3000 block (50 -> 37 us).
    """

    def __init__(self, *, fs_hz: float, channels: Sequence[str], units: Sequence[str], stream_id: str = "",
                 stream: str = "", producer: str = ""):
        channels = _check_names(channels, "channels")
        units = _check_names(units, "units")
        if len(units) != len(channels):
            raise ValueError(f"{len(channels)} channels need as many units, got {len(units)} units")
        if len(set(channels)) != len(channels) or not all(channels):
            raise ValueError(f"channel names must be unique and non-empty, got {channels!r}")
        if not (isinstance(fs_hz, int | float) and math.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be finite and > 0, got {fs_hz!r}")
        self.channels = channels
        self.n_channels = len(channels)
        # The header's constant parts, in the layout's key order (seq, first_sample, fs_hz, n_channels,
        # n_samples, dtype, channels, units, stream_id, stream, producer, then the meta keys).
        dump = lambda v: json.dumps(v, separators=(",", ":"), allow_nan=False)  # noqa: E731
        self._mid = f',"fs_hz":{dump(float(fs_hz))},"n_channels":{self.n_channels},"n_samples":'
        self._tail = "," + dump({"dtype": DTYPE, "channels": list(channels), "units": list(units),
                                 "stream_id": str(stream_id), "stream": str(stream), "producer": str(producer)})[1:-1]

    def encode(self, data: np.ndarray, *, seq: int, first_sample: int, meta: Mapping[str, Any] | None = None) -> bytes:
        """One block (the arguments and errors of :func:`encode_block`)."""
        arr = np.asarray(data, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ValueError(f"block data must have shape (n_channels >= 1, n_samples >= 1), got {arr.shape}")
        if arr.shape[0] != self.n_channels:
            raise ValueError(f"{arr.shape[0]} rows of data need as many channels and units, "
                             f"got {self.n_channels} channels and {self.n_channels} units")
        if not all_finite(arr):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise BlockError(Fault.NON_FINITE, f"sample {bad[1]} of channel {self.channels[bad[0]]!r} is {arr[tuple(bad)]}")
        extra = ""
        if meta:
            for k in meta:
                if k in CORE_FIELDS:
                    raise ValueError(f"meta key {k!r} is a core header field")
            extra = "," + json.dumps(dict(meta), separators=(",", ":"), allow_nan=False)[1:-1]
        text = (f'{{"seq":{_check_int(seq, "seq")},"first_sample":{_check_int(first_sample, "first_sample")}'
                f'{self._mid}{arr.shape[1]}{self._tail}{extra}}}').encode()
        pad = -(PREFIX.size + len(text)) % PAYLOAD_ALIGN
        # One copy of the samples: join reads the (contiguous, little-endian) array's buffer directly.
        samples = memoryview(np.ascontiguousarray(arr)).cast("B")
        return b"".join((PREFIX.pack(MAGIC, SCHEMA_VERSION, len(text) + pad), text, b" " * pad, samples))


def all_finite(a: np.ndarray) -> bool:
    """Whether every element of ``a`` is finite: one pairwise sum (NaN and inf propagate through it, so a
    finite sum proves them absent), and the element-wise test only when the sum is not finite (an
    overflow of huge finite samples)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.add.reduce(a, axis=None)
    return math.isfinite(total) or bool(np.isfinite(a).all())


def _header_field(header: Mapping[str, Any], name: str, kind: type | tuple[type, ...]) -> Any:
    if name not in header:
        raise BlockError(Fault.BAD_HEADER, f"header has no field {name!r}")
    value = header[name]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise BlockError(Fault.BAD_HEADER, f"header field {name!r} has the wrong type: {value!r}")
    return value


def decode_block(
    buf: bytes | bytearray | memoryview,
    *,
    expected_channels: int | Sequence[str] | None = None,
    expected_fs: float | None = None,
    key: str = "",
) -> Block:
    """Parse and validate one block.

    Parameters
    ----------
    buf : bytes
        The whole zenoh payload.
    expected_channels : int or sequence of str, optional
        The channel count, or the exact channel names, the consumer needs.
    expected_fs : float, optional
        The sample rate the consumer needs [Hz] (relative tolerance :data:`FS_RTOL`).
    key : str
        Key expression the payload came from (copied into the block and error messages).

    Raises
    ------
    BlockError
        with ``fault`` ``bad_magic``, ``schema_version``, ``truncated``, ``bad_header``, ``dtype``,
        ``length_mismatch``, ``channel_count``, ``channel_names``, ``sample_rate`` or ``non_finite``.
    """
    buf = bytes(buf)
    if len(buf) < PREFIX.size:
        raise BlockError(Fault.TRUNCATED, f"{len(buf)} bytes is shorter than the {PREFIX.size}-byte prefix")
    magic, version, hlen = PREFIX.unpack_from(buf)
    if magic != MAGIC:
        raise BlockError(Fault.BAD_MAGIC, f"magic {magic!r}, expected {MAGIC!r}")
    if version != SCHEMA_VERSION:
        raise BlockError(Fault.SCHEMA_VERSION, f"schema version {version}, this reader knows {SCHEMA_VERSION}")
    start = PREFIX.size + hlen
    if len(buf) < start:
        raise BlockError(Fault.TRUNCATED, f"header of {hlen} bytes but only {len(buf) - PREFIX.size} follow")
    try:
        header = json.loads(buf[PREFIX.size:start].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BlockError(Fault.BAD_HEADER, f"header is not UTF-8 JSON: {exc}") from None
    if not isinstance(header, dict):
        raise BlockError(Fault.BAD_HEADER, "header is not a JSON object")
    dtype = _header_field(header, "dtype", str)
    if dtype != DTYPE:
        raise BlockError(Fault.DTYPE, f"dtype {dtype!r}, schema {SCHEMA_VERSION} carries only {DTYPE!r}")
    seq = _header_field(header, "seq", int)
    first = _header_field(header, "first_sample", int)
    n_ch = _header_field(header, "n_channels", int)
    n = _header_field(header, "n_samples", int)
    fs = float(_header_field(header, "fs_hz", (int, float)))
    channels = _header_field(header, "channels", list)
    units = _header_field(header, "units", list)
    stream_id = _header_field(header, "stream_id", str)
    stream = _header_field(header, "stream", str)
    producer = _header_field(header, "producer", str)
    if min(seq, first) < 0 or n_ch < 1 or n < 1 or not (math.isfinite(fs) and fs > 0):
        raise BlockError(Fault.BAD_HEADER, f"invalid seq/first_sample/n_channels/n_samples/fs_hz: "
                                           f"{seq}/{first}/{n_ch}/{n}/{fs}")
    if len(channels) != n_ch or len(units) != n_ch or not all(isinstance(c, str) for c in channels + units):
        raise BlockError(Fault.BAD_HEADER, f"n_channels {n_ch} but {len(channels)} channel names and "
                                           f"{len(units)} units")
    size = 8 * n_ch * n
    have = len(buf) - start
    if have < size:
        raise BlockError(Fault.TRUNCATED, f"payload of {have} bytes, {n_ch}x{n} float64 need {size}")
    if have > size:
        raise BlockError(Fault.LENGTH, f"payload of {have} bytes, {n_ch}x{n} float64 need only {size}")
    if expected_channels is not None:
        if isinstance(expected_channels, int):
            if n_ch != expected_channels:
                raise BlockError(Fault.CHANNEL_COUNT, f"{n_ch} channels, expected {expected_channels}")
        else:
            want = list(expected_channels)
            if n_ch != len(want):
                raise BlockError(Fault.CHANNEL_COUNT, f"{n_ch} channels {channels}, expected {len(want)} {want}")
            if channels != want:
                raise BlockError(Fault.CHANNEL_NAMES, f"channels {channels}, expected {want}")
    if expected_fs is not None and not math.isclose(fs, expected_fs, rel_tol=FS_RTOL):
        raise BlockError(Fault.SAMPLE_RATE, f"sample rate {fs} Hz, expected {expected_fs} Hz")
    # A read-only view of the payload (no copy): consumers take blocks as inputs, never change them.
    data = np.frombuffer(buf, dtype=DTYPE, count=n_ch * n, offset=start).reshape(n_ch, n)
    if not all_finite(data):
        bad = np.argwhere(~np.isfinite(data))[0]
        raise BlockError(Fault.NON_FINITE, f"sample {bad[1]} of channel {channels[bad[0]]!r} is {data[tuple(bad)]}")
    meta = {k: v for k, v in header.items() if k not in CORE_FIELDS}
    return Block(seq, first, fs, tuple(channels), tuple(units), data, meta, stream_id, key, stream, producer)


@dataclass(frozen=True)
class Gap:
    """Blocks or samples missing between two accepted blocks of one stream."""

    key: str
    after_seq: int
    seq: int
    missing_blocks: int
    expected_first_sample: int
    first_sample: int

    @property
    def missing_samples(self) -> int:
        return self.first_sample - self.expected_first_sample

    def __str__(self) -> str:
        return (f"gap on {self.key or '?'}: seq {self.after_seq} -> {self.seq} ({self.missing_blocks} blocks), "
                f"first_sample {self.expected_first_sample} -> {self.first_sample} "
                f"({self.missing_samples} samples missing)")


class StreamChecker:
    """Order check of one stream's blocks: monotonic ``seq`` and ``first_sample``, gap detection.

    A block whose ``stream_id`` differs from the previous one starts a new stream (the publisher
    restarted): it is accepted and counted in :attr:`restarts`, not reported as a gap.
    """

    def __init__(self, key: str = ""):
        self.key = key
        self.last: Block | None = None
        self.restarts = 0

    def check(self, block: Block) -> Gap | None:
        """Accept ``block`` and return the :class:`Gap` before it, if any.

        Raises
        ------
        BlockError
            ``non_monotonic`` if ``seq`` does not increase or ``first_sample`` goes back into the previous
            block; the checker's state is then unchanged (the block is rejected).
        """
        last = self.last
        if last is None or block.stream_id != last.stream_id:
            if last is not None:
                self.restarts += 1
            self.last = block
            return None
        if block.seq <= last.seq:
            raise BlockError(Fault.NON_MONOTONIC, f"seq {block.seq} after seq {last.seq} on {self.key or '?'}")
        if block.first_sample < last.end_sample:
            raise BlockError(Fault.NON_MONOTONIC, f"first_sample {block.first_sample} overlaps the previous block "
                                                  f"(samples {last.first_sample}..{last.end_sample - 1}) on {self.key or '?'}")
        self.last = block
        if block.seq != last.seq + 1 or block.first_sample != last.end_sample:
            return Gap(self.key, last.seq, block.seq, block.seq - last.seq - 1, last.end_sample, block.first_sample)
        return None
