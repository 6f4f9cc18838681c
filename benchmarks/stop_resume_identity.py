"""Stop/resume cycles during long runs: is any block accepted under a wrong key? (issue 8, part 2)

    python benchmarks/stop_resume_identity.py [--observer-cycles 20] [--node-cycles 10] [--stop-s 3]

Starts a default bench (launched: zenoh ids, router ACL) with the platform paced at the sample clock, and
keeps long runs going. Then:

1. an outside subscriber (a separate process on ``cmfm/<bench>/**`` that checks every block with the
   bench's own reader, :class:`bench.transport.streams.BlockReceiver`) is stopped with SIGSTOP for
   ``--stop-s`` and resumed with SIGCONT, ``--observer-cycles`` times;
2. a node (the meter, a consumer and a producer) is stopped and resumed the same way, ``--node-cycles``
   times (a stall past the lease drops its link: the run then ends with an error naming the gap, and the
   next run starts).

Prints, per phase, the blocks the observer accepted, the blocks it rejected by fault (``wrong_key`` is the
key-mix) and the nodes' own ``wrong_key`` counts from their status. A block whose header names another
stream is never accepted: it is counted as ``wrong_key``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid

OBSERVER = r"""
import json, sys, threading, time, zenoh
from bench.config import transport_params
from bench.transport.session import open_session
from bench.transport.streams import BlockReceiver
bench = sys.argv[1]
params = transport_params(sys.argv[2])
rx = BlockReceiver(f"cmfm/{bench}/**")
with open_session(params, bench) as s:
    sub = s.declare_subscriber(f"cmfm/{bench}/**", lambda smp: rx.handle(str(smp.key_expr), smp.payload.to_bytes())
                               if not str(smp.key_expr).endswith(("/status", "/alive")) else None)
    while True:
        print(json.dumps(rx.status()), flush=True)
        time.sleep(0.5)
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--observer-cycles", type=int, default=20)
    ap.add_argument("--node-cycles", type=int, default=10)
    ap.add_argument("--stop-s", type=float, default=3.0)
    ap.add_argument("--run-s", type=float, default=60.0, help="duration of each run [s of signal]")
    args = ap.parse_args()

    from bench.config import dumps, load_config, merge
    from bench.lab.node_executor import NodeExecutor
    from bench.runs.setup import campaign_runs, lab_setup
    from bench.transport.node import get_status
    from bench.transport.testing import free_port

    cfg = merge(load_config(), {"experiments": {"duration_s": args.run_s, "discard_s": 0.5},
                                "transport": {"rendezvous": f"tcp/127.0.0.1:{free_port()}"}})
    setup = lab_setup(cfg)
    spec = {r.name: r for r in campaign_runs(setup)}["table2_4"]  # drive on: every stream of the graph
    bench = f"sr{uuid.uuid4().hex[:6]}"
    cfg_path = f"/tmp/{bench}.toml"
    with open(cfg_path, "w") as f:
        f.write(dumps(cfg))
    stop = threading.Event()
    runs = {"done": 0, "failed": 0, "errors": []}

    with NodeExecutor(cfg, bench, realtime=True) as ex:
        def keep_running():
            while not stop.is_set():
                try:
                    ex(setup, spec)
                    runs["done"] += 1
                except Exception as exc:  # a stalled node ends the run: count it, start the next
                    runs["failed"] += 1
                    runs["errors"].append(str(exc)[:160])
                    time.sleep(0.5)

        worker = threading.Thread(target=keep_running, daemon=True)
        worker.start()
        obs = subprocess.Popen([sys.executable, "-c", OBSERVER, bench, cfg_path], stdout=subprocess.PIPE, text=True)
        last = {}

        def read_obs():
            for line in obs.stdout:
                try:
                    last.update(json.loads(line))
                except json.JSONDecodeError:
                    pass

        threading.Thread(target=read_obs, daemon=True).start()
        time.sleep(3)

        def cycle(pid, n, what):
            for _k in range(n):
                time.sleep(2.0)
                os.kill(pid, signal.SIGSTOP)
                time.sleep(args.stop_s)
                os.kill(pid, signal.SIGCONT)
            time.sleep(3.0)
            print(f"{what}: {n} stop/resume cycles of {args.stop_s} s; observer: accepted {last.get('accepted')}, "
                  f"rejected {last.get('rejected')}, gaps {last.get('gaps')}", flush=True)

        cycle(obs.pid, args.observer_cycles, "outside subscriber")
        meter = [p for p in ex.launcher.processes if p.name == "meter"][-1].proc.pid
        cycle(meter, args.node_cycles, "node meter")
        stop.set()
        nodes = {}
        for name in ("meter", "estimator"):
            try:
                st = get_status(ex.session, bench, name)
                nodes[name] = {k: v.get("rejected", {}) for k, v in st["subscribers"].items()}
            except Exception as exc:
                nodes[name] = f"no status: {exc}"
        print("nodes' rejected blocks by input:", json.dumps(nodes), flush=True)
        print(f"runs: {runs['done']} done, {runs['failed']} ended early (stalled node)", flush=True)
        for e in runs["errors"][:3]:
            print("  e.g.", e)
        obs.terminate()
        obs.wait()
        worker.join(timeout=args.run_s + 30)
    wrong = last.get("rejected", {}).get("wrong_key", 0)
    print(f"RESULT: observer wrong_key rejected {wrong}, accepted {last.get('accepted')}")
    os.unlink(cfg_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
