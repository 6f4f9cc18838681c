"""Publishing and subscribing sample streams of blocks (:mod:`bench.transport.codec`).

:class:`StreamPublisher` puts blocks with congestion control BLOCK and reliable delivery, so a slow
consumer slows the producer down instead of losing blocks (back-pressure), and numbers them (``seq``,
``first_sample``). :class:`StreamSubscriber` receives through a bounded :class:`zenoh.handlers.FifoChannel`
drained by its own Python thread (nothing blocks inside zenoh), validates every block, detects gaps and
counts everything for the node's status. Nothing is dropped silently: a rejected block is counted by
fault and logged with its key, a gap is counted and logged.

Back-pressure holds only for consumer stalls shorter than the link lease (``transport.lease_ms``):
a receive thread that stays blocked longer makes zenoh close the link, and the blocks in flight are
lost; the subscriber then reports the gap. A node's streams go through the bench's private data router
(back-pressure among the nodes alone); with ``monitor``, a best-effort copy (DROP, DATA_LOW) goes to
the public router for observers (``docs/topics.md``, "Observers"), and a monitor-rate copy
(:class:`MonitorCopy`, ``cmfm/<bench>/<node>/monitor/<stream>``: decimated, so that observers need not
decode every full-rate block).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zenoh

from bench.transport import keys
from bench.transport.codec import Block, BlockEncoder, BlockError, Fault, Gap, StreamChecker, decode_block
from bench.transport.params import TransportParams
from bench.transport.shm import ShmPool

log = logging.getLogger(__name__)



class BlockPublisher:
    """Number, encode and send the blocks of one stream, whatever carries them: a zenoh publisher
    (:class:`StreamPublisher`) or the in-memory bus of an in-process run.

    Parameters
    ----------
    key : str
        Concrete key expression, normally ``bench.transport.keys.stream(bench, node, name)``.
    channels, units : sequence of str
        Channel names and their SI units, one per row of every block.
    fs_hz : float
        Sample rate [Hz].
    send : callable(bytes)
        Delivers one encoded block.
    meta : mapping, optional
        Extra header keys sent with every block (``run_id``, ``tag``, ...).
    first_sample : int
        Index of the first sample of the first block (normally 0).
    producer : str
        Who makes the blocks (header ``producer``): the zenoh session id, or the in-process node's id.
        Every block also names its stream (header ``stream``, :func:`bench.transport.keys.stream_label`).
    """

    def __init__(
        self,
        key: str,
        channels: Sequence[str],
        units: Sequence[str],
        fs_hz: float,
        send: Callable[[bytes], None],
        *,
        meta: Mapping[str, Any] | None = None,
        first_sample: int = 0,
        producer: str = "",
    ):
        self.key = str(key)
        self.stream = keys.stream_label(self.key)
        self.producer = str(producer)
        self.channels = tuple(channels)
        self.units = tuple(units)
        self.fs_hz = float(fs_hz)
        self.meta = dict(meta or {})
        self.stream_id = uuid.uuid4().hex[:16]
        self.seq = 0
        self.next_sample = int(first_sample)
        self.blocks = 0
        self.samples = 0
        # The stream's constants are checked and serialised once.
        self._encoder = BlockEncoder(fs_hz=self.fs_hz, channels=self.channels, units=self.units,
                                     stream_id=self.stream_id, stream=self.stream, producer=self.producer)
        self._encoder.encode(np.zeros((len(self.channels), 1)), seq=0, first_sample=self.next_sample, meta=self.meta)
        self._send: Callable[[bytes], None] | None = send

    def put(self, data: np.ndarray, *, meta: Mapping[str, Any] | None = None) -> int:
        """Publish one block (blocks while the transport applies back-pressure); returns its ``seq``.

        ``meta`` adds header keys to this block only. Raises ValueError/BlockError for a block of the
        wrong shape or with NaN/inf samples (nothing is sent then).
        """
        if self._send is None:
            raise RuntimeError(f"publisher of {self.key} is closed")
        arr = np.asarray(data, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[0] != len(self.channels):
            raise ValueError(f"block for {self.key} must have shape ({len(self.channels)}, n), got {arr.shape}")
        extra = {**self.meta, **meta} if meta else self.meta
        payload = self._encoder.encode(arr, seq=self.seq, first_sample=self.next_sample, meta=extra)
        self._send(payload)
        seq = self.seq
        self.seq += 1
        self.next_sample += arr.shape[1]
        self.blocks += 1
        self.samples += arr.shape[1]
        return seq

    def status(self) -> dict[str, Any]:
        """Counters for the node's status reply."""
        return {"blocks": self.blocks, "samples": self.samples, "next_seq": self.seq,
                "next_sample": self.next_sample, "fs_hz": self.fs_hz, "channels": list(self.channels),
                "units": list(self.units), "stream_id": self.stream_id, "producer": self.producer}

    def close(self) -> None:
        """Stop sending (idempotent)."""
        self._send = None

    def __enter__(self) -> BlockPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MonitorCopy:
    """The monitor-rate copy of one stream, for observers: the samples whose absolute index is a multiple
    of ``decimation`` (the Rerun view's rule, so the kept set does not depend on the block size), as a
    stream of its own (key :func:`bench.transport.keys.monitor_of`, rate fs / decimation, its own
    ``seq``), put with congestion control DROP and priority DATA_LOW: it never waits.

    Kept samples are sent in blocks of at least ``batch`` samples (an observer's cost is per block), at
    most one per ``interval_s`` of wall clock until ``MAX_BATCHES`` x ``batch`` are held (a bench faster
    than real time sends fewer, longer blocks), and at once for a block flagged ``last`` or on
    :meth:`close`; with ``decimation`` 1 (a spectrum) every block is copied whole as it comes. At most
    ``MAX_BATCHES`` x ``batch`` samples per channel (plus one block's) are held.

    Parameters
    ----------
    session : zenoh.Session
        Where observers are (the node's public session).
    key : str
        The full-rate stream's key.
    channels, units, fs_hz, meta, first_sample, producer
        As for the full-rate stream (:class:`BlockPublisher`).
    decimation : int
        Keep every ``decimation``-th sample (1: every block whole, e.g. a spectrum).
    batch : int
        Samples per monitor block (``[transport] monitor_block_samples``).
    interval_s : float
        Shortest wall-clock time between two monitor blocks [s] (``[transport] monitor_interval_s``).
    """

    MAX_BATCHES = 20
    """A copy sends what it holds once it holds this many batches, however soon after the last block."""

    def __init__(self, session: zenoh.Session, key: str, channels: Sequence[str], units: Sequence[str],
                 fs_hz: float, decimation: int, batch: int, *, meta: Mapping[str, Any] | None = None,
                 first_sample: int = 0, producer: str = "", interval_s: float = TransportParams.monitor_interval_s):
        for name, value in (("decimation", decimation), ("block samples", batch)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"monitor {name} must be an integer >= 1, got {value!r}")
        self.decimation = decimation
        self.batch = batch
        self.interval_s = float(interval_s)
        self._last_sent = -np.inf
        self.key = keys.monitor_of(key)
        self._held: list[np.ndarray] = []
        self._n_held = 0
        self._meta: Mapping[str, Any] | None = None
        self._pub = session.declare_publisher(self.key, congestion_control=zenoh.CongestionControl.DROP,
                                              priority=zenoh.Priority.DATA_LOW)
        try:
            self._blocks = BlockPublisher(self.key, channels, units, fs_hz / decimation, self._pub.put, meta=meta,
                                          first_sample=-(-int(first_sample) // decimation), producer=producer)
        except BaseException:
            self._pub.undeclare()
            raise

    def put(self, data: np.ndarray, first_sample: int, meta: Mapping[str, Any] | None = None) -> None:
        """Copy the kept samples of the full-rate block ``data`` starting at absolute sample ``first_sample``."""
        d = self.decimation
        if d == 1:
            self._blocks.put(data, meta=meta)
            return
        first = (-first_sample) % d
        if first < data.shape[1]:
            kept = data[:, first::d].copy()  # held across blocks: the producer may reuse its array
            self._held.append(kept)
            self._n_held += kept.shape[1]
        if meta:
            self._meta = {**(self._meta or {}), **meta}
        if meta and meta.get("last") is True:
            self.flush()
        elif self._n_held >= self.batch:
            now = time.monotonic()
            if now - self._last_sent >= self.interval_s or self._n_held >= self.MAX_BATCHES * self.batch:
                self.flush()

    def flush(self) -> None:
        """Send the held samples now (one block)."""
        if self._n_held:
            data = self._held[0] if len(self._held) == 1 else np.concatenate(self._held, axis=1)
            self._blocks.put(data, meta=self._meta)
            self._last_sent = time.monotonic()
        self._held, self._n_held, self._meta = [], 0, None

    def close(self) -> None:
        """Send what is held, then undeclare (idempotent)."""
        if self._pub is not None:
            self.flush()
            self._blocks.close()
            self._pub.undeclare()
            self._pub = None


class StreamPublisher(BlockPublisher):
    """Publish a sample stream on one zenoh key: blocks of shape (n_channels, n_samples).

    ``session`` is an open zenoh session; ``params`` (default ``TransportParams()``) gives the poll
    interval of :meth:`wait_matching`; the other parameters are :class:`BlockPublisher`'s. Blocks go out
    with congestion control BLOCK and reliable delivery (back-pressure).

    ``monitor`` is a second session (the node's session on the public router, see ``docs/topics.md``,
    "Observers"): every block, encoded once, is also put there, under the same key, with congestion
    control DROP and priority DATA_LOW, for outside observers. That copy never waits: a slow observer
    loses blocks (its subscriber reports the gap), the data path does not notice.

    Every stream also has a monitor-rate copy (:class:`MonitorCopy`, every ``monitor_decimation``-th
    sample in blocks of ``monitor_block_samples``, defaults from ``params``) on ``monitor`` (or,
    without one, on ``session``).

    ``shm`` (the node's :class:`~bench.transport.shm.ShmPool` on the data router) carries the blocks
    through shared memory when they fit its pool.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        channels: Sequence[str],
        units: Sequence[str],
        fs_hz: float,
        *,
        meta: Mapping[str, Any] | None = None,
        first_sample: int = 0,
        params: TransportParams | None = None,
        monitor: zenoh.Session | None = None,
        monitor_decimation: int | None = None,
        monitor_block_samples: int | None = None,
        shm: ShmPool | None = None,
    ):
        self.params = params or TransportParams()
        decimation = self.params.monitor_decimation if monitor_decimation is None else monitor_decimation
        pub = session.declare_publisher(
            str(key),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        mon = copy = None
        if shm is None:
            data_put = pub.put
        else:
            def data_put(payload: bytes, _put: Any = pub.put, _shm: ShmPool = shm, _pub: Any = pub) -> None:
                if _pub.matching_status.matching:
                    _shm.put(_put, payload)
                else:  # no consumer on the data path: zenoh sends nothing, so copy nothing
                    _put(payload)
        full = data_put
        try:
            if monitor is not None:
                mon = monitor.declare_publisher(str(key), congestion_control=zenoh.CongestionControl.DROP,
                                                priority=zenoh.Priority.DATA_LOW)

                def full(payload: bytes, _data: Any = data_put, _mon: Any = mon) -> None:
                    _data(payload)
                    # ordinary bytes; zenoh would send nothing while no observer matches, but it copies
                    # the payload first (81 us for 2.3 MB, against 1.2 us for the check)
                    if _mon.matching_status.matching:
                        _mon.put(payload)

            producer = str(session.zid())
            batch = self.params.monitor_block_samples if monitor_block_samples is None else monitor_block_samples
            copy = MonitorCopy(monitor if monitor is not None else session, str(key), channels, units, fs_hz,
                               decimation, batch, meta=meta, first_sample=first_sample, producer=producer,
                               interval_s=self.params.monitor_interval_s)
            super().__init__(key, channels, units, fs_hz, full, meta=meta, first_sample=first_sample,
                             producer=producer)
        except BaseException:
            pub.undeclare()
            if mon is not None:
                mon.undeclare()
            if copy is not None:
                copy.close()
            raise
        self._pub = pub
        self._mon = mon
        self._copy = copy

    def put(self, data: np.ndarray, *, meta: Mapping[str, Any] | None = None) -> int:
        """:meth:`BlockPublisher.put`, then the block's monitor-rate copy (never waits)."""
        first = self.next_sample
        seq = super().put(data, meta=meta)
        self._copy.put(np.asarray(data, dtype=np.float64), first, meta)
        return seq

    @property
    def matching(self) -> bool:
        """Whether at least one subscriber currently matches the key."""
        return bool(self._pub.matching_status.matching)

    def wait_matching(self, timeout_s: float) -> bool:
        """Wait until a subscriber matches (blocks put before that reach nobody); returns success."""
        deadline = time.monotonic() + timeout_s
        while not self.matching:
            if time.monotonic() > deadline:
                return False
            time.sleep(self.params.match_poll_s)
        return True

    def close(self) -> None:
        """Undeclare the publisher (idempotent)."""
        super().close()
        if self._pub is not None:
            self._pub.undeclare()
            self._pub = None
        if self._mon is not None:
            self._mon.undeclare()
            self._mon = None
        if self._copy is not None:
            self._copy.close()
            self._copy = None


@dataclass
class StreamCounters:
    """What a subscriber has seen so far (all keys of a wildcard subscription together)."""

    received: int = 0
    """Payloads received."""
    accepted: int = 0
    """Blocks that passed validation and the order check."""
    samples: int = 0
    """Samples per channel in the accepted blocks."""
    rejected: dict[str, int] = field(default_factory=dict)
    """Rejected payloads by fault code."""
    gaps: int = 0
    missing_blocks: int = 0
    missing_samples: int = 0
    restarts: int = 0
    """Publisher restarts seen (a new ``stream_id`` on a key)."""
    callback_errors: int = 0
    """Exceptions raised by the ``on_block`` callback (logged with traceback)."""
    ignored: int = 0
    """Valid blocks the ``accept`` predicate turned away (another run's): not order-checked, not delivered."""

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def as_dict(self) -> dict[str, Any]:
        return {"received": self.received, "accepted": self.accepted, "samples": self.samples,
                "rejected": dict(self.rejected), "rejected_total": self.rejected_total, "gaps": self.gaps,
                "missing_blocks": self.missing_blocks, "missing_samples": self.missing_samples,
                "restarts": self.restarts, "callback_errors": self.callback_errors, "ignored": self.ignored}


class _RateLimitedLog:
    """One log line per (key, kind) per ``interval_s`` [s], with the count of suppressed lines."""

    def __init__(self, interval_s: float) -> None:
        self.interval_s = interval_s
        self._last: dict[tuple[str, str], float] = {}
        self._suppressed: dict[tuple[str, str], int] = {}

    def warning(self, key: str, kind: str, message: str, level: int = logging.WARNING) -> None:
        now = time.monotonic()
        k = (key, kind)
        if now - self._last.get(k, -np.inf) < self.interval_s:
            self._suppressed[k] = self._suppressed.get(k, 0) + 1
            return
        more = self._suppressed.pop(k, 0)
        self._last[k] = now
        log.log(level, "%s%s", message, f" (+{more} more since last report)" if more else "")


class BlockReceiver:
    """Validate, order-check and count the blocks of a stream, whatever delivers them (a zenoh
    subscriber, or the in-memory bus of an in-process run): one implementation of the reader's checks.

    Parameters are those of :class:`StreamSubscriber` (``key`` names the stream in messages).

    Before the order check, every block must say what it is: its header ``stream`` must be the stream of
    the key it arrived on (else ``wrong_key``), and, when the stream's producer is known (``producer``),
    its header ``producer`` must name it (else ``foreign_producer``). Then ``accept(block)`` decides
    whether the block is wanted at all (a node's current run): one it turns away is counted as
    ``ignored`` and never touches the stream's order check, so a block of another run cannot make the
    real next block look out of order.
    """

    def __init__(
        self,
        key: str,
        *,
        expected_channels: int | Sequence[str] | None = None,
        expected_fs: float | None = None,
        on_block: Callable[[Block], None] | None = None,
        on_error: Callable[[str, BlockError], None] | None = None,
        on_gap: Callable[[Gap], None] | None = None,
        log_interval_s: float = TransportParams.log_interval_s,
        max_bytes: int = TransportParams.max_block_bytes,
        max_channels: int = TransportParams.max_channels,
        best_effort: bool = False,
        producer: str | Callable[[str], str | None] | None = None,
        accept: Callable[[Block], bool] | None = None,
    ):
        self.key = str(key)
        self.max_bytes = max_bytes
        self.max_channels = max_channels
        self.best_effort = best_effort
        self.producer = producer
        self.accept = accept
        self.expected_channels = expected_channels
        self.expected_fs = expected_fs
        self.on_block = on_block
        self.on_error = on_error
        self.on_gap = on_gap
        self.counters = StreamCounters()
        self._lock = threading.Lock()
        self._checkers: dict[str, StreamChecker] = {}
        self._log = _RateLimitedLog(log_interval_s)

    def handle(self, key: str, payload: bytes) -> Block | None:
        """Take one payload received on ``key``: the accepted block (after ``on_block``), or None."""
        with self._lock:
            self.counters.received += 1
        try:
            if len(payload) > self.max_bytes:
                raise BlockError(Fault.TOO_LARGE, f"block of {len(payload)} bytes on {key}, the limit is "
                                                  f"{self.max_bytes} ([transport] max_block_bytes)")
            block = decode_block(payload, expected_channels=self.expected_channels,
                                 expected_fs=self.expected_fs, key=key)
            if block.n_channels > self.max_channels:
                raise BlockError(Fault.CHANNEL_COUNT, f"block of {block.n_channels} channels on {key}, the limit "
                                                      f"is {self.max_channels} ([transport] max_channels)")
            self._check_identity(key, block)
            if self.accept is not None and not self.accept(block):
                with self._lock:
                    self.counters.ignored += 1
                return None
            checker = self._checkers.setdefault(key, StreamChecker(key))
            restarts = checker.restarts
            gap = checker.check(block)
        except BlockError as err:
            with self._lock:
                self.counters.rejected[err.fault] = self.counters.rejected.get(err.fault, 0) + 1
            self._log.warning(key, err.fault, f"rejected block on {key}: {err}")
            if self.on_error is not None:
                self._call(self.on_error, key, err)
            return None
        with self._lock:
            self.counters.accepted += 1
            self.counters.samples += block.n_samples
            self.counters.restarts += checker.restarts - restarts
            if gap is not None:
                self.counters.gaps += 1
                self.counters.missing_blocks += gap.missing_blocks
                self.counters.missing_samples += gap.missing_samples
        if gap is not None:
            # An observer's best-effort copy loses blocks by design: counted, logged at INFO.
            self._log.warning(key, "gap", str(gap), logging.INFO if self.best_effort else logging.WARNING)
            if self.on_gap is not None:
                self._call(self.on_gap, gap)
        if self.on_block is not None:
            self._call(self.on_block, block)
        return block

    def _check_identity(self, key: str, block: Block) -> None:
        """BlockError ``wrong_key`` / ``foreign_producer`` unless the block is what its key says."""
        want = keys.stream_label(key)
        if block.stream != want:
            raise BlockError(Fault.WRONG_KEY, f"block of stream {block.stream!r} (producer {block.producer!r}, "
                                              f"seq {block.seq}) arrived on {key}, whose stream is {want!r}")
        producer = self.producer(key) if callable(self.producer) else self.producer
        if producer and block.producer != producer:
            raise BlockError(Fault.FOREIGN_PRODUCER, f"block on {key} names producer {block.producer!r}, "
                                                     f"the stream's producer is {producer!r}")

    def _call(self, fn: Callable[..., None], *args: Any) -> None:
        try:
            fn(*args)
        except Exception:
            with self._lock:
                self.counters.callback_errors += 1
            log.exception("callback %r of the subscriber on %s failed", fn, self.key)

    def snapshot(self) -> StreamCounters:
        """A consistent copy of the counters."""
        with self._lock:
            c = self.counters
            return StreamCounters(c.received, c.accepted, c.samples, dict(c.rejected), c.gaps, c.missing_blocks,
                                  c.missing_samples, c.restarts, c.callback_errors, c.ignored)

    def status(self) -> dict[str, Any]:
        """Counters for the node's status reply."""
        return self.snapshot().as_dict()


class StreamSubscriber:
    """Receive, validate and order-check a sample stream (a concrete key or a wildcard expression).

    Parameters
    ----------
    session : zenoh.Session
        An open session.
    key : str
        Key expression; with a wildcard every matching key has its own order check.
    expected_channels : int or sequence of str, optional
        Channel count or exact channel names a block must have (else rejected, ``channel_count`` or
        ``channel_names``).
    expected_fs : float, optional
        Sample rate a block must have [Hz] (else rejected, ``sample_rate``).
    on_block : callable(Block), optional
        Called on the subscriber's own thread for every accepted block, in order. Without it, blocks
        queue for :meth:`recv`. A slow callback back-pressures the publisher.
    on_error : callable(str, BlockError), optional
        Called with the key and the error for every rejected payload (after it is counted and logged).
    on_gap : callable(Gap), optional
        Called for every gap (after it is counted and logged), before the block after the gap.
    capacity : int, optional
        Size of the bounded FIFO between zenoh and the drain thread (and of the :meth:`recv` queue);
        default ``params.subscriber_capacity``.
    params : TransportParams, optional
        Capacity, poll intervals and timeouts; default ``TransportParams()``.
    best_effort : bool
        An observer of the best-effort copy (``docs/topics.md``, "Observers"): gaps are counted as ever
        but logged at INFO, not WARNING (they are expected when it falls behind).
    producer : str or callable(key) -> str or None, optional
        The zenoh id of the session that produces the stream (or a function of the key giving it): a
        block naming another producer is rejected (``foreign_producer``).
    accept : callable(Block) -> bool, optional
        Whether a valid block is wanted (e.g. belongs to the current run); one turned away is counted
        (``ignored``) and does not touch the order check.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        *,
        expected_channels: int | Sequence[str] | None = None,
        expected_fs: float | None = None,
        on_block: Callable[[Block], None] | None = None,
        on_error: Callable[[str, BlockError], None] | None = None,
        on_gap: Callable[[Gap], None] | None = None,
        capacity: int | None = None,
        params: TransportParams | None = None,
        best_effort: bool = False,
        producer: str | Callable[[str], str | None] | None = None,
        accept: Callable[[Block], bool] | None = None,
    ):
        self.params = params or TransportParams()
        capacity = self.params.subscriber_capacity if capacity is None else capacity
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity!r}")
        self.key = str(key)
        self.on_block = on_block
        self._rx = BlockReceiver(self.key, expected_channels=expected_channels, expected_fs=expected_fs,
                                 on_block=on_block, on_error=on_error, on_gap=on_gap,
                                 log_interval_s=self.params.log_interval_s, max_bytes=self.params.max_block_bytes,
                                 max_channels=self.params.max_channels, best_effort=best_effort,
                                 producer=producer, accept=accept)
        self._queue: queue.Queue[Block] | None = queue.Queue(maxsize=capacity) if on_block is None else None
        self._closing = threading.Event()
        self._sub = session.declare_subscriber(self.key, zenoh.handlers.FifoChannel(capacity))
        self._thread = threading.Thread(target=self._drain, args=(self._sub.handler,),
                                        name=f"sub {self.key}", daemon=True)
        self._thread.start()

    @property
    def counters(self) -> StreamCounters:
        return self._rx.counters

    # ------------------------------------------------------------------ drain thread
    def _drain(self, handler: Any) -> None:
        while True:
            try:
                sample = handler.recv()
            except zenoh.ZError:  # the channel is closed and empty: the subscriber was undeclared
                return
            key, payload = str(sample.key_expr), sample.payload.to_bytes()
            del sample  # a shared-memory buffer returns to its producer's pool only once no one holds it
            self._handle(key, payload)

    def _handle(self, key: str, payload: bytes) -> None:
        block = self._rx.handle(key, payload)
        if block is not None and self.on_block is None:
            self._enqueue(block)

    def _enqueue(self, block: Block) -> None:
        assert self._queue is not None
        while not self._closing.is_set():
            try:
                self._queue.put(block, timeout=self.params.queue_put_poll_s)  # full: back-pressure, but stay stoppable
                return
            except queue.Full:
                continue

    # ------------------------------------------------------------------ public
    def recv(self, timeout_s: float | None = None) -> Block | None:
        """The next accepted block (pull mode, without ``on_block``), or None after ``timeout_s``."""
        if self._queue is None:
            raise RuntimeError("recv() needs a subscriber without on_block")
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def snapshot(self) -> StreamCounters:
        """A consistent copy of the counters."""
        return self._rx.snapshot()

    def status(self) -> dict[str, Any]:
        """Counters for the node's status reply."""
        return self._rx.status()

    def wait_for(self, accepted: int, timeout_s: float) -> bool:
        """Wait until ``accepted`` blocks have been accepted (for tests and start-up); returns success."""
        deadline = time.monotonic() + timeout_s
        while self.snapshot().accepted < accepted:
            if time.monotonic() > deadline:
                return False
            time.sleep(self.params.match_poll_s)
        return True

    def close(self, timeout_s: float | None = None) -> None:
        """Undeclare the subscriber and join the drain thread (blocks already received are processed).

        Waits at most ``timeout_s`` for the thread (default ``params.subscriber_close_timeout_s``).
        """
        if self._sub is None:
            return
        self._closing.set()
        self._sub.undeclare()
        self._sub = None
        if threading.current_thread() is not self._thread:
            self._thread.join(self.params.subscriber_close_timeout_s if timeout_s is None else timeout_s)

    def __enter__(self) -> StreamSubscriber:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def bench_subscriber(session: zenoh.Session, bench: str) -> Callable[..., StreamSubscriber]:
    """``subscribe(node, stream, **kwargs)`` -> a :class:`StreamSubscriber` on ``cmfm/<bench>/<node>/<stream>``
    (for observers such as the Rerun bridge)."""
    from bench.transport import keys

    def subscribe(node: str, stream: str, **kwargs: Any) -> StreamSubscriber:
        return StreamSubscriber(session, keys.stream(bench, node, stream), **kwargs)

    return subscribe
