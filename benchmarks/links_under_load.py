"""Campaigns through the node processes while CPU-bound processes run beside them (issue 8, part 3).

::

    python benchmarks/links_under_load.py [--campaigns 20] [--hogs 2] [--duration S] [--json FILE]

Each campaign is a fresh bench (router, data router, three nodes), as ``bench reproduce`` starts it,
running every campaign run. Beside it run ``--hogs`` pure-Python busy loops. Printed per campaign: wall
time, whether every run completed, the nodes' liveliness tokens that went during it (a link drop shows
as one), the gaps the nodes' subscribers counted; at the end the totals.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.config import load_config  # noqa: E402
from bench.lab.executor import RunIncomplete  # noqa: E402
from bench.lab.node_executor import NodeExecutor  # noqa: E402
from bench.lab.reproduce import run_campaign  # noqa: E402
from bench.nodes.common import NODE_NAMES  # noqa: E402
from bench.runs.setup import lab_setup  # noqa: E402
from bench.transport import keys  # noqa: E402
from bench.transport.node import LivelinessWatcher, get_status  # noqa: E402

HOG = "while True: pass"


def gaps(ex: NodeExecutor) -> int:
    total = 0
    for name in NODE_NAMES:
        for c in get_status(ex.session, ex.bench, name)["subscribers"].values():
            total += c["missing_blocks"]
    return total


def one_campaign(cfg, duration_s: float | None) -> dict:
    setup = lab_setup(cfg, duration_s)
    drops: list[str] = []
    t0 = time.monotonic()
    out = {"ok": False, "error": None, "token_drops": [], "missing_blocks": None}
    try:
        with NodeExecutor(cfg, f"load{uuid.uuid4().hex[:6]}") as ex:
            watch = LivelinessWatcher(ex.session, keys.all_alive(ex.bench),
                                      lambda key, alive: None if alive else drops.append(keys.parse(key).node))
            try:
                _, wall = run_campaign(setup, ex)
                out["ok"] = True
                out["campaign_s"] = round(wall, 2)
                out["missing_blocks"] = gaps(ex)
            except RunIncomplete as exc:
                out["error"] = str(exc)
            finally:
                out["token_drops"] = list(drops)
                watch.close()
    except Exception as exc:  # noqa: BLE001 - reported, the benchmark goes on
        out["error"] = f"{type(exc).__name__}: {exc}"
    out["wall_s"] = round(time.monotonic() - t0, 2)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--campaigns", type=int, default=20)
    ap.add_argument("--hogs", type=int, default=2)
    ap.add_argument("--duration", type=float, default=None, help="run duration [s] (default: the config's)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    cfg = load_config()
    hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(args.hogs)]
    results = []
    try:
        for k in range(args.campaigns):
            r = one_campaign(cfg, args.duration)
            results.append(r)
            print(f"campaign {k + 1:2d}/{args.campaigns}: {'ok    ' if r['ok'] else 'FAILED'} wall {r['wall_s']:7.1f} s"
                  f"  token drops {r['token_drops'] or 0}  missing blocks {r['missing_blocks']}"
                  + (f"  error: {r['error']}" if r["error"] else ""), flush=True)
            if args.json:
                args.json.write_text(json.dumps(results, indent=1))
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    failed = sum(not r["ok"] for r in results)
    drops = sum(len(r["token_drops"]) for r in results)
    walls = [r["wall_s"] for r in results]
    print(f"{len(results)} campaigns beside {args.hogs} CPU hogs: {failed} failed, {drops} token drops, "
          f"wall min/median/max {min(walls):.1f}/{sorted(walls)[len(walls) // 2]:.1f}/{max(walls):.1f} s")
    return 1 if failed or drops else 0


if __name__ == "__main__":
    sys.exit(main())
