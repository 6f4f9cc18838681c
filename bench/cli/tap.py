"""``bench tap KEY``: watch any sample stream of a running bench.

Subscribes to a key expression (a concrete stream such as ``cmfm/default/meter/sensors`` or a wildcard
such as ``cmfm/default/**``) and prints, once per interval and at the end, per key: blocks/s, samples/s,
gaps, rejected blocks by fault, and per channel the mean, RMS, minimum and maximum of the samples of
that interval (the end report: of the whole run).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.transport import keys
from bench.transport.codec import Block, BlockError, decode_block
from bench.transport.session import TransportParams, open_session
from bench.transport.streams import StreamCounters, StreamSubscriber


@dataclass
class ChannelStats:
    """Running statistics of one channel: count, sum, sum of squares, extremes."""

    unit: str = ""
    n: int = 0
    total: float = 0.0
    total_sq: float = 0.0
    lo: float = math.inf
    hi: float = -math.inf

    def add(self, x: np.ndarray) -> None:
        self.add_sums(x.size, float(x.sum()), float(np.dot(x, x)), float(x.min()), float(x.max()))

    def add_sums(self, n: int, total: float, total_sq: float, lo: float, hi: float) -> None:
        """Add the count, sum, sum of squares and extremes of some samples."""
        self.n += n
        self.total += total
        self.total_sq += total_sq
        self.lo = min(self.lo, lo)
        self.hi = max(self.hi, hi)

    @property
    def mean(self) -> float:
        return self.total / self.n if self.n else math.nan

    @property
    def rms(self) -> float:
        return math.sqrt(self.total_sq / self.n) if self.n else math.nan

    def as_dict(self) -> dict[str, float | int | str]:
        return {"unit": self.unit, "n": self.n, "mean": self.mean, "rms": self.rms, "min": self.lo, "max": self.hi}


@dataclass
class KeyStats:
    """Blocks, samples and channel statistics of one key over some time."""

    blocks: int = 0
    samples: int = 0
    fs_hz: float = math.nan
    channels: dict[str, ChannelStats] = field(default_factory=dict)

    def add(self, block: Block, sums: tuple[list[float], ...] | None = None) -> None:
        """Add ``block``; ``sums`` (:func:`block_sums`) when already computed for it."""
        self.blocks += 1
        self.samples += block.n_samples
        self.fs_hz = block.fs_hz
        total, total_sq, lo, hi = block_sums(block.data) if sums is None else sums
        for k, (name, unit) in enumerate(zip(block.channels, block.units, strict=True)):
            self.channels.setdefault(name, ChannelStats(unit)).add_sums(block.n_samples, total[k], total_sq[k],
                                                                      lo[k], hi[k])


def block_sums(data: np.ndarray) -> tuple[list[float], ...]:
    """Per channel (row) of ``data``: sum, sum of squares, minimum, maximum; four array operations for the
    whole block (an observer's cost is per block: a monitor-rate tap takes every block of the bench)."""
    return (data.sum(axis=1).tolist(), np.einsum("ij,ij->i", data, data).tolist(), data.min(axis=1).tolist(),
            data.max(axis=1).tolist())


@dataclass
class TapStats:
    """The result of :func:`tap`: totals over the whole run."""

    key: str
    duration_s: float
    per_key: dict[str, KeyStats]
    counters: StreamCounters

    @property
    def blocks(self) -> int:
        return sum(k.blocks for k in self.per_key.values())

    @property
    def samples(self) -> int:
        return sum(k.samples for k in self.per_key.values())

    @property
    def gaps(self) -> int:
        return self.counters.gaps

    @property
    def rejected(self) -> dict[str, int]:
        return dict(self.counters.rejected)


def _report(stats: dict[str, KeyStats], counters: StreamCounters, dt: float, title: str) -> list[str]:
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(counters.rejected.items())) or "0"
    lines = [f"{title}: gaps {counters.gaps} ({counters.missing_blocks} blocks, {counters.missing_samples} samples "
             f"missing), rejected {rejected}"]
    if not stats:
        lines.append("  (no blocks)")
    for key in sorted(stats):
        s = stats[key]
        lines.append(f"  {key}: {s.blocks / dt:.1f} blocks/s, {s.samples / dt:.1f} samples/s "
                     f"({s.blocks} blocks, fs {s.fs_hz:g} Hz)")
        for name, c in s.channels.items():
            lines.append(f"    {name} [{c.unit}]: mean {c.mean:+.6g}  rms {c.rms:.6g}  min {c.lo:+.6g}  max {c.hi:+.6g}")
    return lines


def tap(
    key: str,
    connect: Sequence[str] | None = None,
    duration_s: float | None = None,
    max_blocks: int | None = None,
    out: Callable[[str], object] = print,
    *,
    params: TransportParams | None = None,
    listen: Sequence[str] | None = None,
    config_file: str | Path | None = None,
    interval_s: float = 1.0,
) -> TapStats:
    """Subscribe to ``key`` and print rates, gaps, rejections and channel statistics.

    Parameters
    ----------
    key : str
        Key expression, e.g. ``cmfm/default/meter/sensors`` or ``cmfm/default/**``.
    connect : sequence of str, optional
        Endpoints to connect to; default the rendezvous endpoint of the bench named in ``key``
        (required when that chunk is a wildcard).
    duration_s : float, optional
        Stop after this long [s]; default: until ``max_blocks`` or Ctrl-C.
    max_blocks : int, optional
        Stop after this many accepted blocks.
    out : callable(str)
        Where the report lines go (one call per line).
    params : TransportParams, optional
        Default: the config's ``[transport]``.
    listen, config_file
        Endpoint override / Zenoh JSON5 config file of the tap's session.
    interval_s : float
        Report interval [s].
    """
    params = params or TransportParams()
    bench = keys.bench_of(key)
    if bench is None:
        if not connect and config_file is None:
            raise ValueError(f"key {key!r} names no bench (cmfm/<bench>/...): give the endpoint to connect to")
        bench = "tap"  # only used for the derived rendezvous, which connect/config_file replace
    if max_blocks is not None and max_blocks < 1:
        raise ValueError(f"max_blocks must be >= 1, got {max_blocks!r}")
    lock = threading.Lock()
    done = threading.Event()
    interval: dict[str, KeyStats] = {}
    total: dict[str, KeyStats] = {}
    accepted = 0

    def on_block(block: Block) -> None:
        nonlocal accepted
        with lock:
            if done.is_set():
                return
            sums = block_sums(block.data)
            interval.setdefault(block.key, KeyStats()).add(block, sums)
            total.setdefault(block.key, KeyStats()).add(block, sums)
            accepted += 1
            if max_blocks is not None and accepted >= max_blocks:
                done.set()

    t0 = time.monotonic()
    # A client of the router: it sees every publisher of the bench at once (see session_config).
    with open_session(params, bench, mode="client", connect=connect, listen=listen,
                      config_file=config_file) as session:
        sub = StreamSubscriber(session, key, on_block=on_block, capacity=params.subscriber_capacity)
        try:
            last = t0
            while not done.is_set():
                now = time.monotonic()
                end = t0 + duration_s if duration_s is not None else math.inf
                if now >= end:
                    break
                if done.wait(min(last + interval_s, end) - now):
                    break
                now = time.monotonic()
                if now - last >= interval_s:
                    with lock:
                        snapshot = dict(interval)
                        interval.clear()
                    for line in _report(snapshot, sub.snapshot(), now - last, f"[{now - t0:7.1f} s] {key}"):
                        out(line)
                    last = now
        except KeyboardInterrupt:
            pass
        finally:
            sub.close()
        counters = sub.snapshot()
    duration = time.monotonic() - t0
    with lock:
        done.set()
        final = dict(total)
    for line in _report(final, counters, duration, f"total {key} over {duration:.1f} s"):
        out(line)
    return TapStats(key, duration, final, counters)


def cli_decoder(key: str, value: bytes) -> str:
    """A ``zenoh-cli`` decoder: one JSON line per block (header fields and per-channel mean/min/max).

    Register it as entry point ``cmfm = "bench.cli.tap:cli_decoder"`` in the group
    ``zenoh_cli.codecs.decoders`` and run ``zenoh ... subscribe -k 'cmfm/default/**' --decoder cmfm``.
    """
    try:
        b = decode_block(value)
    except BlockError as err:
        return json.dumps({"key": str(key), "fault": err.fault, "error": str(err)})
    return json.dumps({
        "key": str(key), "seq": b.seq, "first_sample": b.first_sample, "fs_hz": b.fs_hz, "n_samples": b.n_samples,
        "channels": {c: {"unit": u, "mean": float(r.mean()), "min": float(r.min()), "max": float(r.max())}
                     for c, u, r in zip(b.channels, b.units, b.data, strict=True)},
        **b.meta,
    })
