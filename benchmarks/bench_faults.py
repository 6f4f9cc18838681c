"""Timings that the fast tests deliberately do not assert (they check the events; here they are measured).

Run: ``python benchmarks/bench_faults.py [--repeat N]``. Prints, on loopback with the default ``[transport]``:

- back-pressure: the longest ``put`` of an unpaced producer while its consumer pauses 0.4 s (shorter than
  the 1 s lease), i.e. how long BLOCK holds the producer (the fast test: the producer is held, nothing lost);
- a killed node: the time from SIGKILL to the ``on_peer(name, False)`` event of a watching node;
- a signal: the time from SIGINT/SIGTERM to the node's clean exit;
- a lost node in a run: the time from SIGKILL of the meter to the executor's ``RunIncomplete``, and from
  SIGSTOP of the estimator (hung: seen after the lease) to the same.
"""

from __future__ import annotations

import argparse
import re
import signal
import statistics
import subprocess
import threading
import time
import uuid

from bench.transport import keys
from bench.transport.node import Node, alive_nodes
from bench.transport.session import open_session
from bench.transport.streams import StreamSubscriber
from bench.transport.testing import demo_argv, loopback_params, router


def _summary(name: str, values: list[float]) -> None:
    print(f"{name}: median {statistics.median(values):.3f} s, max {max(values):.3f} s "
          f"({len(values)} runs: {', '.join(f'{v:.3f}' for v in values)})", flush=True)


def backpressure(params, session, stall_s: float = 0.4, n_blocks: int = 600) -> float:
    bench = f"bp{uuid.uuid4().hex[:6]}"

    def slow(block):
        if block.seq == 10:
            time.sleep(stall_s)

    with StreamSubscriber(session, keys.stream(bench, "demo", "signal"), on_block=slow, capacity=4) as sub:
        out = subprocess.run(demo_argv(bench, params.rendezvous, "--wait-matching", "30", "--blocks", str(n_blocks),
                                       "--block", "2000"), capture_output=True, text=True, check=True).stdout
        sub.wait_for(n_blocks, 60.0)
    m = re.search(r"longest put ([\d.]+) s", out)
    assert m, out
    return float(m.group(1))


def killed_node(params) -> float:
    bench = f"kn{uuid.uuid4().hex[:6]}"
    gone = threading.Event()
    t_gone = []

    def on_peer(name, alive):
        if name == "demo" and not alive:
            t_gone.append(time.monotonic())
            gone.set()

    with Node(bench, "watcher", params, handle_signals=False, on_peer=on_peer) as node:
        proc = subprocess.Popen(demo_argv(bench, params.rendezvous, "--rate", "20", "--linger"))
        try:
            assert node.wait_for_peers(["demo"], 60.0)
            t_kill = time.monotonic()
            proc.kill()
            assert gone.wait(60.0)
            return t_gone[0] - t_kill
        finally:
            proc.kill()
            proc.wait()


def signal_stop(params, session, sig) -> float:
    bench = f"sg{uuid.uuid4().hex[:6]}"
    proc = subprocess.Popen(demo_argv(bench, params.rendezvous, "--rate", "20", "--linger"), stdout=subprocess.DEVNULL)
    try:
        while "demo" not in alive_nodes(session, bench):
            time.sleep(0.05)
        t0 = time.monotonic()
        proc.send_signal(sig)
        try:
            proc.wait(60.0)
        except subprocess.TimeoutExpired:  # observed once (of ~20) on a loaded machine: reported, not hidden
            print(f"{sig.name}: the demo node did not exit within 60 s of the signal", flush=True)
            return float("inf")
        return time.monotonic() - t0
    finally:
        proc.kill()
        proc.wait()


def lost_node_in_run(repeat: int) -> tuple[list[float], list[float]]:
    from bench.config import load_config, merge
    from bench.lab.node_executor import NodeExecutor, RunIncomplete
    from bench.runs.setup import campaign_runs, lab_setup
    from bench.transport.testing import free_port

    cfg = merge(merge(load_config(), {"experiments": {"duration_s": 2.5, "discard_s": 0.5}}),
                {"transport": {"rendezvous": f"tcp/127.0.0.1:{free_port()}"}})
    setup = lab_setup(cfg)
    runs = {r.name: r for r in campaign_runs(setup)}
    killed, hung = [], []
    with NodeExecutor(cfg, f"bf{uuid.uuid4().hex[:6]}", realtime=True) as ex:
        for _ in range(repeat):
            for name, fault, out in (("meter", lambda p: p.kill(), killed),
                                     ("estimator", lambda p: p.send_signal(signal.SIGSTOP), hung)):
                proc = [p for p in ex.launcher.processes if p.name == name][-1].proc
                t_fault = []

                def inject(proc=proc, fault=fault, t_fault=t_fault):
                    time.sleep(1.0)
                    t_fault.append(time.monotonic())
                    fault(proc)

                th = threading.Thread(target=inject)
                th.start()
                try:
                    ex(setup, runs["table2_3"])
                    raise RuntimeError(f"the run survived the fault of node {name}")
                except RunIncomplete:
                    out.append(time.monotonic() - t_fault[0])
                finally:
                    th.join()
                    proc.send_signal(signal.SIGCONT)
                ex(setup, runs["table2_3"])  # the executor restarts or reconnects the node
    return killed, hung


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="repetitions of each measurement")
    ap.add_argument("--no-runs", action="store_true", help="skip the node-executor measurements (slowest)")
    args = ap.parse_args()
    params = loopback_params()
    with router(params), open_session(params, "bench-faults") as session:
        _summary("back-pressure: longest put while the consumer pauses 0.4 s",
                 [backpressure(params, session) for _ in range(args.repeat)])
        _summary("killed node: SIGKILL -> on_peer(gone)", [killed_node(params) for _ in range(args.repeat)])
        for sig in (signal.SIGINT, signal.SIGTERM):
            _summary(f"{sig.name}: signal -> clean exit", [signal_stop(params, session, sig) for _ in range(args.repeat)])
    if not args.no_runs:
        killed, hung = lost_node_in_run(args.repeat)
        _summary("run with a killed meter: SIGKILL -> RunIncomplete", killed)
        _summary("run with a hung estimator: SIGSTOP -> RunIncomplete", hung)


if __name__ == "__main__":
    main()
