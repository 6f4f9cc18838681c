"""Benchmark of the campaign through the Zenoh node processes against the same campaign in one process.

Prints:

* the wall time of the default campaign's runs in process and through the nodes (router + three nodes
  on loopback, started once; the runs alternate between the two paths so the machine's drifting load
  affects both alike), their ratio (goal, issue 10: <= 0.6, the processes overlapping as a pipeline),
  simulated time / wall time, and the CPU time of each path (every process; numba's loading is done
  before, in this process and in each node while it starts, so neither path's first run pays it); then the CPU time of each
  stage's own work (the node's library calls, ``RunResult.cpu``) on both paths: what the same calls cost in
  a node process against one process;
* the nodes' unavoidable CPU on this host and the wall ratio it allows: their stages' own work, the
  in-process path's work outside the stages (the same encoding, decoding and bookkeeping), the two
  copies per block that zenoh-python's API adds (into a shared-memory buffer, out of a payload; timed
  here on one block, warm), and the router, over the cores (or the busiest stage): what the pipeline
  would reach if the nodes' own transport code cost nothing more and the stages overlapped perfectly;
  then how busy the nodes kept the cores (their CPU over cores x wall) and the ratio their CPU allows;
* the sustained stream rate of each node over the campaign (samples/s per channel, blocks/s, MB/s);
* the campaign's wall time with 0, 1, 2, 5 and 10 extra ``bench tap`` subscriber processes on the
  platform's monitor-rate streams ``platform/monitor/*`` (goal: <= 10 % slower; ``--tap-streams full``:
  on the full-rate ``platform/*``), over runs of ``--tap-duration`` seconds;
* the peak memory (``VmHWM`` of ``/proc/<pid>/status``) of each node process after one long run of each
  of ``--memory-runs`` seconds (fresh processes for each).

Run: ``python benchmarks/bench_nodes.py [--duration S] [--tap-duration S] [--taps 0,1,2,5,10]
[--memory-runs 60,600]``. The machine's other load shows in every number: compare within one output.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import uuid

import bench  # noqa: F401  (first: it sets OPENBLAS_NUM_THREADS=1 before numpy loads OpenBLAS, as the CLI does)
import numpy as np
import zenoh

from bench.lab.executor import run_in_process
from bench.runs.setup import campaign_runs, lab_setup
from bench.config import ConfigError, load_config, merge
from bench.lab.node_executor import NodeExecutor
from bench.nodes.common import NODE_NAMES, stream_rates
from bench.nodes.graph import GRAPH, Rate
from bench.transport import keys
from bench.transport.node import get_status
from bench.transport.testing import free_port
from dsp_kernels import compiled

# Channels per published stream of each node (platform: casing 6 + accelerometers 6; meter: sensors 2,
# casing accelerometers 6, drive 2, phase 2 at the decimated rate (1 by default)).
CHANNELS_OUT = {"platform": 12, "meter": 12}


def vm_hwm_mib(pid: int) -> float:
    """Peak resident set size of process ``pid`` [MiB]."""
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmHWM for pid {pid}")


BLOCK_SIZE: int | None = None  # --block-size: [experiments] block_size for every measurement


def bench_cfg(duration_s: float | None = None):
    over = {"transport": {"rendezvous": f"tcp/127.0.0.1:{free_port()}"}}
    if BLOCK_SIZE is not None:
        over["experiments"] = {"block_size": BLOCK_SIZE}
    if duration_s is not None:
        over.setdefault("experiments", {})["duration_s"] = duration_s
    return merge(load_config(), over)


def cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far [s]."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def node_cpu(ex) -> dict[str, float]:
    return {p.name: cpu_s(p.proc.pid) for p in ex.launcher.processes if p.proc.poll() is None}


STAGES = ("controller", "excitation_platform", "meter", "estimator")


def add_stage_cpu(total: dict[str, float], result) -> None:
    """Add a run's per-stage thread CPU times (``RunResult.cpu``) to ``total``."""
    for k in STAGES:
        total[k] += getattr(result.cpu, k)


def stream_bytes(cfg, runs_done) -> tuple[float, float]:
    """Sample bytes the nodes put on the data path over ``runs_done`` ((spec, simulated s) pairs), and the
    bytes their consumers take off it (each stream once per consumer node) [B]. Spectra are left out
    (a few hundred kB per run), so both are lower bounds."""
    rates = stream_rates(cfg)
    put = taken = 0.0
    for spec, duration_s in runs_done:
        n_total = int(round(duration_s * rates.fs_hz))
        for stream in GRAPH.streams:
            if stream.rate is Rate.SPECTRUM or not stream.when.applies(spec.drive_on):
                continue
            b = 8.0 * len(stream.channels) * rates.samples(stream, n_total)
            put += b
            taken += b * len(stream.consumers)
    return put, taken


def copy_cost_s_per_byte(block_bytes: int, repeats: int = 30) -> tuple[float, float]:
    """Median CPU cost of the two copies zenoh-python's API adds to a block on the data path [s/B]: the
    producer's ``ZShmMut[:] = bytes`` (a shared-memory buffer takes only bytes, no buffer protocol) and
    the consumer's ``ZBytes.to_bytes()`` (a payload gives no view of its memory). Timed here on one
    block of the campaign's size with a warm cache: in the pipeline they cost at least this."""
    payload = np.random.default_rng(0).standard_normal(block_bytes // 8).tobytes()
    provider = zenoh.shm.ShmProvider.default_backend(4 * len(payload))
    into, out = [], []
    for _ in range(repeats):
        buf = provider.alloc(len(payload))
        c0 = time.thread_time()
        buf[:] = payload
        into.append(time.thread_time() - c0)
        zb = zenoh.ZBytes(payload)
        c0 = time.thread_time()
        zb.to_bytes()
        out.append(time.thread_time() - c0)
        del buf, zb
        provider.garbage_collect()
    return float(np.median(into)) / len(payload), float(np.median(out)) / len(payload)


def campaign_comparison(duration_s: float | None) -> None:
    """Each run in process, then through the nodes, alternately (the machine's load drifts alike for both)."""
    cfg = bench_cfg()
    compiled.warm_up()  # as each node does while it starts: neither path's first run pays numba's loading
    t0 = time.perf_counter()
    setup = lab_setup(cfg, duration_s)
    runs = campaign_runs(setup)
    prep = time.perf_counter() - t0  # setup and excitation planning: the same for both paths
    wall_in = wall_nodes = cpu_in = cpu_client = simulated = 0.0
    statuses = []
    runs_done = []
    stage_cpu = {"in": dict.fromkeys(STAGES, 0.0), "nodes": dict.fromkeys(STAGES, 0.0)}
    t0 = time.perf_counter()
    with NodeExecutor(cfg, f"bn{uuid.uuid4().hex[:6]}") as ex:
        startup = time.perf_counter() - t0
        cpu0 = node_cpu(ex)
        for spec in runs:
            c0, t0 = time.process_time(), time.perf_counter()
            result = run_in_process(setup, spec)
            wall_in += time.perf_counter() - t0
            cpu_in += time.process_time() - c0
            add_stage_cpu(stage_cpu["in"], result)
            c0, t0 = time.process_time(), time.perf_counter()
            result = ex(setup, spec)
            wall_nodes += time.perf_counter() - t0
            cpu_client += time.process_time() - c0
            add_stage_cpu(stage_cpu["nodes"], result)
            simulated += result.duration_s  # the broadband run has its schedule's length
            runs_done.append((spec, result.duration_s))
            statuses.append(ex.run_statuses())
        cpu1 = node_cpu(ex)
        pools = {n: get_status(ex.session, ex.bench, n).get("shared_memory") for n in NODE_NAMES}
    cpu_nodes = {n: cpu1[n] - cpu0[n] for n in cpu1}
    print(f"campaign: {len(runs)} runs, {simulated:g} s simulated (+ {prep:.2f} s setup and excitation "
          f"planning, common to both)")
    print(f"  in process:        wall {wall_in:7.2f} s, {simulated / wall_in:6.1f}x real time; CPU {cpu_in:6.2f} s")
    print(f"  through the nodes: wall {wall_nodes:7.2f} s, {simulated / wall_nodes:6.1f}x real time; CPU "
          f"{sum(cpu_nodes.values()) + cpu_client:6.2f} s (" + ", ".join(
              f"{n} {c:.2f}" for n, c in cpu_nodes.items()) + f", client {cpu_client:.2f}); "
          f"+ {startup:.1f} s to start router and nodes")
    print(f"  ratio nodes / in process: wall {wall_nodes / wall_in:.3f} (goal <= 0.6: a pipeline), with start-up "
          f"{(wall_nodes + startup) / wall_in:.3f}; CPU {(sum(cpu_nodes.values()) + cpu_client) / cpu_in:.3f}")
    print("  data path in shared memory ([transport] data_shared_memory; blocks / sent as bytes because the pool "
          "was full): " + ", ".join(f"{n} {p['blocks']} / {p['fallbacks']}" for n, p in pools.items() if p and
                                    p["blocks"] + p["fallbacks"]) if any(pools.values()) else "  data path: no shared memory")
    print("  CPU of the stages' own work (thread time in each node's library objects: the same calls on the same "
          "data), through the nodes / in process: " + ", ".join(
              f"{k} {stage_cpu['nodes'][k]:.2f} / {stage_cpu['in'][k]:.2f} s ({stage_cpu['nodes'][k] / stage_cpu['in'][k]:.2f}x)"
              for k in STAGES if stage_cpu["in"][k] > 0))
    # What the nodes cannot avoid on this host: the stages' own work as the nodes run it, the in-process
    # path's work outside the stages (encoding, decoding, bookkeeping: the same code), the two copies per
    # block the zenoh-python API adds, and the router; on os.cpu_count() cores, or the busiest process.
    put, taken = stream_bytes(cfg, runs_done)
    into_s, out_s = copy_cost_s_per_byte(8 * 6 * setup.block_size)
    copies = put * into_s + taken * out_s
    stage_nodes = sum(stage_cpu["nodes"].values())
    outside = cpu_in - sum(stage_cpu["in"].values())
    cpu_min = stage_nodes + outside + copies + cpu_nodes.get("router", 0.0)
    cores = os.cpu_count() or 1
    wall_min = max(cpu_min / cores, max(stage_cpu["nodes"].values()))
    print(f"  the nodes' unavoidable CPU on this host: their stages' own work {stage_nodes:.2f} s + the in-process "
          f"path's work outside the stages (encode, decode, bookkeeping) {outside:.2f} s + the copies zenoh-python "
          f"adds ({put / 1e9:.1f} GB into shared memory at {1e-9 / into_s:.1f} GB/s, {taken / 1e9:.1f} GB out at "
          f"{1e-9 / out_s:.1f} GB/s: {copies:.2f} s) + the router {cpu_nodes.get('router', 0.0):.2f} s = "
          f"{cpu_min:.2f} s; on {cores} cores the wall ratio cannot be below {wall_min / wall_in:.3f} (measured "
          f"{wall_nodes / wall_in:.3f}, goal 0.6)")
    cpu_all = sum(cpu_nodes.values()) + cpu_client
    print(f"  the processes' CPU over the cores' time: {cpu_all / (cores * wall_nodes):.0%} busy while the nodes ran "
          f"the campaign (the rest is the pipeline waiting: each run's start and end, and its stages' hand-offs); "
          f"at 100 % this CPU gives a wall ratio of {cpu_all / cores / wall_in:.3f}")
    block = setup.block_size
    for node in ("platform", "meter"):
        samples = sum(s[node]["samples"] for s in statuses)
        busy = sum(s[node]["wall_s"] for s in statuses)
        ch = CHANNELS_OUT[node]
        print(f"  {node:9s} streamed {samples / busy:12,.0f} samples/s per channel, {samples / block / busy:7.1f} "
              f"blocks/s per stream, {8 * ch * samples / busy / 1e6:6.1f} MB/s ({ch} channels) while running")
    samples = sum(s["estimator"]["samples"] for s in statuses)
    busy = sum(s["estimator"]["wall_s"] for s in statuses)
    print(f"  estimator consumed {samples / busy:12,.0f} samples/s (accelerometers, sensors, drive, phase)")


def tap_scaling(duration_s: float, taps: list[int], streams: str = "monitor") -> None:
    cfg = bench_cfg()
    bench_name = f"bt{uuid.uuid4().hex[:6]}"
    setup = lab_setup(cfg, duration_s)
    runs = campaign_runs(setup)
    base = None
    pattern = f"{keys.bench_root(bench_name)}/platform/{'monitor/' if streams == 'monitor' else ''}*"
    print(f"extra `bench tap` subscribers on {pattern} ({len(runs)} runs of {duration_s:g} s; "
          f"each tap is a process of its own, competing for the same cores):")
    with NodeExecutor(cfg, bench_name) as ex:
        rendezvous = ex.params.rendezvous
        for n in [*taps, taps[0]]:  # the first count again at the end: the drift of the machine's load
            code = ("import sys; from bench.cli.tap import tap; "
                    "tap(sys.argv[1], [sys.argv[2]], duration_s=None, out=lambda line: None)")
            procs = [subprocess.Popen([sys.executable, "-c", code, pattern, rendezvous],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(n)]
            try:
                time.sleep(2.0 + 0.3 * n)  # let the taps import and subscribe
                cpu0, tap0 = node_cpu(ex), sum(cpu_s(p.pid) for p in procs)
                t0 = time.perf_counter()
                for spec in runs:
                    ex(setup, spec)
                wall = time.perf_counter() - t0
                cpu1, tap1 = node_cpu(ex), sum(cpu_s(p.pid) for p in procs)
            finally:
                for p in procs:
                    p.terminate()
                for p in procs:
                    p.wait(10)
            base = base or wall
            print(f"  {n:2d} taps: wall {wall:6.2f} s, {wall / base - 1:+6.1%} against {taps[0]} taps; CPU: platform "
                  f"{cpu1['platform'] - cpu0['platform']:.2f} s, router {cpu1['router'] - cpu0['router']:.2f} s, "
                  f"taps {tap1 - tap0:.2f} s")


def memory(durations: list[float]) -> None:
    print("peak memory (VmHWM) per process after one run (table2_5, fresh processes each):")
    for d in durations:
        cfg = bench_cfg(d)
        setup = lab_setup(cfg)
        spec = next(r for r in campaign_runs(setup) if r.name == "table2_5")
        with NodeExecutor(cfg, f"bm{uuid.uuid4().hex[:6]}") as ex:
            before = {p.name: vm_hwm_mib(p.proc.pid) for p in ex.launcher.processes}
            t0 = time.perf_counter()
            ex(setup, spec)
            wall = time.perf_counter() - t0
            after = {p.name: vm_hwm_mib(p.proc.pid) for p in ex.launcher.processes}
        print(f"  {d:6g} s run ({wall:5.1f} s wall): " + ", ".join(
            f"{n} {after[n]:.0f} MiB (idle {before[n]:.0f})" for n in ("router", *NODE_NAMES)))
        if d <= 60:
            t0 = time.perf_counter()
            run_in_process(setup, spec)
            print(f"           in process: {time.perf_counter() - t0:5.1f} s wall")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None, help="seconds per campaign run (default: config)")
    ap.add_argument("--tap-duration", type=float, default=10.0, help="seconds per run of the tap measurement")
    ap.add_argument("--taps", default="0,1,2,5,10", help="tap counts to measure ('' to skip)")
    ap.add_argument("--tap-streams", choices=("monitor", "full"), default="monitor",
                    help="the taps subscribe to the platform's monitor-rate or full-rate streams")
    ap.add_argument("--memory-runs", default="60,600", help="run lengths of the memory measurement [s] ('' skips)")
    ap.add_argument("--block-size", type=int, default=None, help="[experiments] block_size (default: config)")
    args = ap.parse_args()
    print(f"load average at start {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores; the machine's other load "
          f"shows in every wall time, less in CPU times)", flush=True)
    global BLOCK_SIZE
    BLOCK_SIZE = args.block_size
    try:
        campaign_comparison(args.duration)
    except ConfigError as exc:  # e.g. a --duration shorter than the discarded start
        print(f"bench_nodes: {exc}", file=sys.stderr)
        sys.exit(2)
    if args.taps:
        tap_scaling(args.tap_duration, [int(x) for x in args.taps.split(",")], args.tap_streams)
    if args.memory_runs:
        memory([float(x) for x in args.memory_runs.split(",")])
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
