"""Outside observers cannot hurt the data path (docs/topics.md, "Observers").

Real processes: a bench through the node processes, and outside observers that are plain zenoh clients
with default settings on the bench's public router (``benchmarks/observers.py observer``): one blocks
forever in its callback, five sleep 50 ms per block. The node-to-node streams go through the bench's
private data router, the observers get a best-effort copy: no run fails, the nodes miss no block, and
the campaign is not held back. The full must-show (ten 20 s campaigns, at most 15 % slower) is the slow
test at the end and ``python benchmarks/observers.py``.
"""

import sys
import time
import uuid
from pathlib import Path

import pytest

from bench.lab.node_executor import NodeExecutor
from bench.lab.reproduce import run_campaign
from bench.nodes.common import NODE_NAMES
from bench.runs.setup import campaign_runs, lab_setup
from bench.transport.node import get_status
from bench.transport.session import rendezvous_endpoint
from tests.bench.nodes.test_nodes import short_cfg

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import observers  # noqa: E402  (benchmarks/observers.py)


def _missing(ex) -> int:
    return sum(c["missing_blocks"] for n in NODE_NAMES for c in get_status(ex.session, ex.bench, n)["subscribers"].values())


def _runs(ex, setup, specs) -> float:
    t0 = time.monotonic()
    for spec in specs:
        ex(setup, spec)
    return time.monotonic() - t0


@pytest.mark.parametrize("key", ["platform/casing", "**"])
def test_six_slow_observers_cannot_hold_the_nodes(key):
    cfg = short_cfg()
    setup = lab_setup(cfg)
    specs = [r for r in campaign_runs(setup) if r.name in ("table2_1", "table2_3", "broadband")]
    with NodeExecutor(cfg, f"to{uuid.uuid4().hex[:6]}") as ex:
        procs = observers.start_observers(rendezvous_endpoint(ex.params, ex.bench), f"cmfm/{ex.bench}/{key}")
        try:
            # One observer blocks forever: were the data path held by it, the runs would never end (the
            # executor's stall limit would fail them). They complete, whole: nothing held, nothing lost.
            _runs(ex, setup, specs)  # raises RunIncomplete if a run fails
            received = [p.poll() for p in procs]
        finally:
            observers.stop_observers(procs)
        assert received == [None] * 6  # all six were there throughout
        assert _missing(ex) == 0
    # How much slower the campaign is beside them is a wall-clock matter: the slow test below and
    # benchmarks/observers.py.


@pytest.mark.slow
def test_ten_20_s_campaigns_beside_six_slow_observers():
    # The must-show: 10 repetitions, no run fails, no block lost, at most 15 % slower.
    cfg = short_cfg()
    setup = lab_setup(cfg, 20.0)
    alone, observed = [], []
    with NodeExecutor(cfg, f"to{uuid.uuid4().hex[:6]}") as ex:
        ep = rendezvous_endpoint(ex.params, ex.bench)
        for _ in range(10):
            alone.append(run_campaign(setup, ex)[1])
            procs = observers.start_observers(ep, f"cmfm/{ex.bench}/platform/casing")
            try:
                observed.append(run_campaign(setup, ex)[1])
            finally:
                observers.stop_observers(procs)
        assert _missing(ex) == 0
    assert sorted(observed)[5] <= 1.15 * sorted(alone)[5], (alone, observed)
