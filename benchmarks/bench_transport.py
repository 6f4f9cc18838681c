"""Transport cost on loopback: CPU per block of a node-to-node stream against raw zenoh, and a status round trip.

Run: ``python benchmarks/bench_transport.py [--blocks N]``. For each block shape, the launcher starts the
bench's router (public and data router, one process) and two processes of this script: a source node
that publishes ``N`` blocks as fast as the stream takes them (:class:`bench.transport.streams.StreamPublisher`
on the node's data session, with the observers' copies, as the platform does) and a sink node that
receives them (:class:`bench.transport.streams.StreamSubscriber`, ``on_block`` handing each block to its
main thread, as the platform and controller nodes do). Then the same with raw zenoh in the same
processes and routers: ``put`` of the same bytes, ``recv`` + ``to_bytes`` on a FIFO channel (the floor:
what any zenoh client pays to move those bytes). Printed per shape: CPU microseconds per block of the
source, the router and the sink (``/proc/<pid>/stat``, so the machine's other load hardly distorts it),
their sum against the floor's, and the block rate.
"""

from __future__ import annotations

import argparse
import os
import queue
import statistics
import sys
import time
import uuid

import numpy as np

CASES = ((6, 2400), (6, 24000), (2, 2400))  # (channels, samples per block)
STREAM = "signal"


def cpu_s(pid: int | str = "self") -> float:
    """User + system CPU time of process ``pid`` so far [s]."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def source(bench: str, mode: str, n_ch: int, n: int, blocks: int) -> int:
    """Publish ``blocks`` blocks once the sink matches; print the CPU seconds spent on them."""
    import zenoh

    from bench.transport.node import Node
    from bench.transport.params import TransportParams

    data = np.random.default_rng(1).standard_normal((n_ch, n))
    with Node(bench, "src", TransportParams(), handle_signals=False) as node:
        channels = [f"c{k}" for k in range(n_ch)]
        pub = node.publisher(STREAM, channels, ["1"] * n_ch, 24000.0, meta={"run_id": "bench-transport"})
        raw = node.data_session.declare_publisher(f"cmfm/{bench}/src/raw", congestion_control=zenoh.CongestionControl.BLOCK,
                                                  reliability=zenoh.Reliability.RELIABLE)
        payload = None
        if mode == "raw":
            from bench.transport.codec import encode_block
            payload = encode_block(data, seq=0, first_sample=0, fs_hz=24000.0, channels=channels, units=["1"] * n_ch)
        deadline = time.monotonic() + 30.0
        while not (raw.matching_status.matching if mode == "raw" else pub.matching):
            if time.monotonic() > deadline:
                return 1
            time.sleep(0.01)
        time.sleep(0.3)
        c0 = cpu_s()
        for _ in range(blocks):
            if payload is None:
                pub.put(data)
            else:
                raw.put(payload)
        print(f"cpu {cpu_s() - c0}", flush=True)
        node.wait(30.0)  # until the benchmark stops it (the sink may still be receiving)
    return 0


def sink(bench: str, mode: str, n_ch: int, n: int, blocks: int) -> int:
    """Receive ``blocks`` blocks, each handed to this main thread; print the CPU seconds from the first."""
    from bench.transport.node import Node
    from bench.transport.params import TransportParams

    inbox: queue.Queue = queue.Queue()
    with Node(bench, "sink", TransportParams(), handle_signals=False) as node:
        if mode == "raw":
            import zenoh

            sub = node.data_session.declare_subscriber(f"cmfm/{bench}/src/raw", zenoh.handlers.FifoChannel(64))
            print("ready", flush=True)
            first = sub.handler.recv().payload.to_bytes()
            c0 = cpu_s()
            for _ in range(blocks - 1):
                sub.handler.recv().payload.to_bytes()
            del first
        else:
            node.subscriber("src", STREAM, expected_channels=n_ch, on_block=inbox.put)
            print("ready", flush=True)
            inbox.get()
            c0 = cpu_s()
            for _ in range(blocks - 1):
                inbox.get()
        print(f"cpu {cpu_s() - c0}", flush=True)
    return 0


def measure(mode: str, n_ch: int, n: int, blocks: int) -> dict[str, float]:
    import subprocess

    from bench.transport.launcher import launch
    from bench.transport.params import TransportParams

    bench = f"bx{uuid.uuid4().hex[:6]}"  # the rendezvous port derives from the name
    params = TransportParams()
    here = os.path.abspath(__file__)
    args = [mode, str(n_ch), str(n), str(blocks)]
    argv = {"sink": [sys.executable, here, "sink", bench, *args], "src": [sys.executable, here, "source", bench, *args]}
    import tempfile

    with tempfile.TemporaryDirectory() as logs, launch({}, bench, params=params, identities=False, log_dir=logs) as la:
        sk = subprocess.Popen(argv["sink"], env=la.env, stdout=subprocess.PIPE, text=True)
        assert sk.stdout is not None and sk.stdout.readline().strip() == "ready"
        router = next(p for p in la.processes if p.name == "router").proc.pid
        r0 = cpu_s(router)
        t0 = time.perf_counter()
        src = subprocess.Popen(argv["src"], env=la.env, stdout=subprocess.PIPE, text=True)
        assert src.stdout is not None
        out_src = src.stdout.readline().split()
        out_sink = sk.stdout.readline().split()
        wall = time.perf_counter() - t0
        r1 = cpu_s(router)
        src.terminate()
        src.wait(10)
        sk.wait(10)
    per = 1e6 / blocks
    return {"source": float(out_src[1]) * per, "router": (r1 - r0) * per, "sink": float(out_sink[1]) * per,
            "rate": blocks / wall}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] in ("source", "sink"):
        fn = source if sys.argv[1] == "source" else sink
        sys.exit(fn(sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6])))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=2000, help="blocks of 2400 samples per case (fewer when larger)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} (2-core machine: CPU per block is what to compare)")
    for n_ch, n in CASES:
        blocks = max(50, args.blocks * 2400 // n)
        got = {m: measure(m, n_ch, n, blocks) for m in ("raw", "bench")}
        b, r = got["bench"], got["raw"]
        tb, tr = b["source"] + b["router"] + b["sink"], r["source"] + r["router"] + r["sink"]
        print(f"{n_ch}x{n} float64 ({8 * n_ch * n / 1e3:.0f} kB), {blocks} blocks: CPU us/block source "
              f"{b['source']:.0f} (raw {r['source']:.0f}), router {b['router']:.0f} (raw {r['router']:.0f}), sink "
              f"{b['sink']:.0f} (raw {r['sink']:.0f}); total {tb:.0f} us = {tb / tr:.2f}x raw zenoh; "
              f"{b['rate']:,.0f} blocks/s (raw {r['rate']:,.0f})", flush=True)
    status_round_trip()


def status_round_trip() -> None:
    from bench.transport.node import Node, get_status
    from bench.transport.session import open_session
    from bench.transport.testing import loopback_params, router

    params = loopback_params()
    bench = "bench-speed"
    with router(params), open_session(params, bench) as session, Node(bench, "probe", params, handle_signals=False):
        times = []
        for _ in range(200):
            t0 = time.perf_counter()
            get_status(session, bench, "probe")
            times.append(time.perf_counter() - t0)
    print(f"status query round trip: median {1e3 * statistics.median(times):.2f} ms, "
          f"max {1e3 * max(times):.2f} ms (200 queries)")


if __name__ == "__main__":
    main()
