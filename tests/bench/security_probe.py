"""The operator's side of tests/bench/test_security.py, run inside namespace B (not a test module)."""

from __future__ import annotations

import json
import threading
import time

import zenoh

from bench.config import load_config
from bench.lab import node_executor
from bench.runs.setup import campaign_runs, lab_setup
from bench.transport.node import CommandError, call
from bench.transport.session import open_session


def _open(path: str) -> zenoh.Session:
    return zenoh.open(zenoh.Config.from_file(path))


def operator_probe(bench: str, cfg_path: str, operator_cfg: str, observer_cfg: str, endpoint: str,
                   node_cfg: str) -> dict:
    """A short run as the operator, and the refusals: unauthenticated client, observer put/command/capture."""
    out: dict = {}
    real_open = node_executor.open_session
    node_executor.open_session = lambda params, b, **kw: open_session(params, b, config_file=operator_cfg, **kw)
    cfg = load_config(cfg_path)
    setup = lab_setup(cfg)
    spec = {r.name: r for r in campaign_runs(setup)}["table2_1"]
    # Unauthenticated: TLS without a client certificate.
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "client", "connect": {"endpoints": [endpoint], "timeout_ms": 3000},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": {"root_ca_certificate": json.loads(
            zenoh.Config.from_file(operator_cfg).get_json("transport/link/tls/root_ca_certificate"))}}}}))
    try:
        s = zenoh.open(conf)
        s.close()
        out["unauthenticated"] = "connected"
    except zenoh.ZError:
        out["unauthenticated"] = "refused"
    obs = _open(observer_cfg)
    seen, captured, probe_got = [], [], []
    obs.declare_subscriber(f"cmfm/{bench}/**", lambda s: seen.append(1))
    obs.declare_queryable(f"cmfm/{bench}/*/cmd/start_run", lambda q: captured.append(1))
    op = _open(operator_cfg)
    op.declare_subscriber(f"cmfm/{bench}/probe/x", lambda s: probe_got.append(1))
    try:
        with node_executor.NodeExecutor(cfg, bench, launch=False) as ex:
            t = threading.Thread(target=lambda: out.setdefault("result", ex(setup, spec)))
            t.start()
            t.join(180)
            out["run"] = "done" if "result" in out else "failed"
            out.pop("result", None)
    except Exception as exc:
        out["run"] = f"failed: {exc}"
    for _k in range(5):
        obs.put(f"cmfm/{bench}/probe/x", b"observer data")
    time.sleep(1.0)  # nothing to wait for: the router drops these puts
    out["observer_put_delivered"] = len(probe_got)
    node = _open(node_cfg)  # the same puts from a node's session do arrive: the ACL, not the path, drops them
    for _k in range(5):
        node.put(f"cmfm/{bench}/probe/x", b"node data")
    deadline = time.monotonic() + 5
    while len(probe_got) < 5 and time.monotonic() < deadline:
        time.sleep(0.05)
    out["node_put_delivered"] = len(probe_got)
    node.close()
    try:
        call(obs, bench, "meter", "run_status", timeout_s=2.0)
        out["observer_command"] = "answered"
    except CommandError:
        out["observer_command"] = "refused"
    out["observer_subscribed"] = len(seen)
    out["observer_capture"] = len(captured)
    node_executor.open_session = real_open
    return out
