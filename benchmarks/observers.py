"""Outside observers beside campaigns through the node processes (issue 8, part 1).

::

    python benchmarks/observers.py [--repetitions 10] [--duration 20] [--key platform/casing] [--json FILE]

One bench (router, data router, three nodes) stays up. Each repetition runs the whole campaign twice:
once alone and once with six outside observers, separate processes that are plain zenoh clients with
default settings on the bench's public router: one blocks forever in its callback on the first block,
five sleep 50 ms per block. Printed per repetition: both wall times, whether every run completed, the
blocks the nodes' subscribers missed, what the observers received; at the end the totals and the
slow-down (median with / median without).

``python benchmarks/observers.py observer ENDPOINT KEY SLEEP_S`` is one observer (SLEEP_S < 0: forever).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def observer(endpoint: str, key: str, sleep_s: float) -> int:
    """A zenoh client with default settings (only the endpoint and no multicast set) that is slow."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    count = [0]
    forever = threading.Event()

    def on_sample(sample) -> None:
        count[0] += 1
        if sleep_s < 0:
            forever.wait()
        time.sleep(sleep_s)

    session = zenoh.open(conf)
    session.declare_subscriber(key, on_sample)
    print("subscribed", flush=True)
    while True:  # killed by the benchmark
        time.sleep(1.0)
        print(f"received {count[0]}", flush=True)


def start_observers(endpoint: str, key: str, n_slow: int = 5, slow_s: float = 0.05) -> list[subprocess.Popen]:
    """One observer that blocks forever and ``n_slow`` that sleep ``slow_s`` per block; returns once
    each has subscribed."""
    procs = []
    for sleep_s in [-1.0] + [slow_s] * n_slow:
        procs.append(subprocess.Popen([sys.executable, __file__, "observer", endpoint, key, str(sleep_s)],
                                      stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True))
    for p in procs:
        assert p.stdout is not None and p.stdout.readline().strip() == "subscribed"
    time.sleep(0.5)  # the subscriptions reach the router
    return procs


def stop_observers(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.kill()
    for p in procs:
        p.wait()


def missing_blocks(ex) -> int:
    from bench.nodes.common import NODE_NAMES
    from bench.transport.node import get_status

    return sum(c["missing_blocks"] for name in NODE_NAMES
               for c in get_status(ex.session, ex.bench, name)["subscribers"].values())


def campaign(ex, setup) -> tuple[bool, float, str]:
    from bench.lab.executor import RunIncomplete
    from bench.lab.reproduce import run_campaign

    t0 = time.monotonic()
    try:
        run_campaign(setup, ex)
        return True, time.monotonic() - t0, ""
    except RunIncomplete as exc:
        return False, time.monotonic() - t0, str(exc)


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "observer":
        return observer(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repetitions", type=int, default=10)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--key", default="platform/casing", help="node/stream the observers subscribe to ('**': all)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    from bench.config import load_config
    from bench.lab.node_executor import NodeExecutor
    from bench.runs.setup import lab_setup
    from bench.transport.session import rendezvous_endpoint

    cfg = load_config()
    setup = lab_setup(cfg, args.duration)
    rows = []
    with NodeExecutor(cfg, f"obs{uuid.uuid4().hex[:6]}") as ex:
        endpoint = rendezvous_endpoint(ex.params, ex.bench)
        key = f"cmfm/{ex.bench}/{args.key}"
        for k in range(args.repetitions):
            before = missing_blocks(ex)
            ok0, t_alone, err0 = campaign(ex, setup)
            procs = start_observers(endpoint, key)
            try:
                ok1, t_obs, err1 = campaign(ex, setup)
            finally:
                stop_observers(procs)
            lost = missing_blocks(ex) - before
            row = {"alone_s": round(t_alone, 2), "observed_s": round(t_obs, 2), "ok_alone": ok0, "ok_observed": ok1,
                   "errors": [e for e in (err0, err1) if e], "missing_blocks": lost}
            rows.append(row)
            print(f"repetition {k + 1:2d}: alone {t_alone:6.1f} s, with observers {t_obs:6.1f} s "
                  f"({t_obs / t_alone - 1:+.0%}); runs {'ok' if ok0 and ok1 else 'FAILED'}; "
                  f"blocks missed by nodes {lost}" + (f"; {row['errors']}" if row["errors"] else ""), flush=True)
            if args.json:
                args.json.write_text(json.dumps(rows, indent=1))
    failed = sum(not (r["ok_alone"] and r["ok_observed"]) for r in rows)
    lost = sum(r["missing_blocks"] for r in rows)
    med0 = statistics.median(r["alone_s"] for r in rows)
    med1 = statistics.median(r["observed_s"] for r in rows)
    print(f"{len(rows)} repetitions: {failed} failed, {lost} blocks lost by the nodes; campaign median "
          f"{med0:.1f} s alone, {med1:.1f} s with six slow observers ({med1 / med0 - 1:+.1%})")
    return 1 if failed or lost else 0


if __name__ == "__main__":
    sys.exit(main())
