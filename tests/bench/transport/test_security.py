"""Across machines: zenoh's mutual TLS and access control, in two network namespaces (issue 8, part 4).

Namespace ``A`` holds the router (``tls/10.77.<n>.1``), namespace ``B`` the three nodes and the operator,
each with a certificate of the test's CA: the nodes' common name is ``node``, the operator's
``operator``, an observer's ``observer``. The router's access control (role files from
``bench.transport.security.role_config``) lets nodes publish and serve, the operator query, the
observer only subscribe. Shows: a short run works; a client without a certificate is refused; an
observer that publishes or commands is refused. Also: a router on a non-loopback address without
authentication refuses to start unless ``--insecure``. Skips unless root with ``ip`` and ``openssl``.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import pytest

from bench.nodes.graph import GRAPH

ROOT = Path(__file__).resolve().parents[3]
PY = sys.executable


def _router_argv(*args):
    return [PY, "-m", "bench.transport.router", "--bench", "sx", *args]


def test_router_on_a_non_loopback_address_without_auth_refuses_to_start():
    r = subprocess.run(_router_argv("--listen", "tcp/0.0.0.0:18777"), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "tcp/0.0.0.0:18777" in lines[0] and "--insecure" in lines[0], r.stderr


def test_router_with_insecure_starts_and_says_so(tmp_path):
    from bench.transport.testing import free_port

    port = free_port()
    p = subprocess.Popen(_router_argv("--listen", f"tcp/0.0.0.0:{port}", "--insecure"), stderr=subprocess.PIPE,
                         text=True)
    try:
        line, warned = "", False
        deadline = time.monotonic() + 30
        while "listening" not in line and time.monotonic() < deadline and p.poll() is None:
            line = p.stderr.readline()
            if "--insecure" in line:
                warned = True
        assert "listening" in line and warned
    finally:
        p.terminate()
        p.wait(10)


# ----------------------------------------------------------------------------------- two namespaces
def _need_netns():
    if os.geteuid() != 0:
        pytest.skip("needs root for ip netns")
    for tool in ("ip", "openssl"):
        if shutil.which(tool) is None:
            pytest.skip(f"needs {tool}")


def _sh(*argv, check=True):
    return subprocess.run(list(argv), capture_output=True, text=True, check=check, timeout=60)


def _certs(d: Path, router_ip: str) -> None:
    _sh("openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=cmfm-test-ca",
        "-keyout", str(d / "ca.key"), "-out", str(d / "ca.pem"))
    for name, cn in (("router", "router"), ("node", "node"), ("operator", "operator"), ("observer", "observer")):
        _sh("openssl", "req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={cn}", "-keyout", str(d / f"{name}.key"),
            "-out", str(d / f"{name}.csr"))
        ext = d / f"{name}.ext"
        ext.write_text(f"subjectAltName=IP:{router_ip}\n" if name == "router" else "basicConstraints=CA:FALSE\n")
        _sh("openssl", "x509", "-req", "-in", str(d / f"{name}.csr"), "-CA", str(d / "ca.pem"), "-CAkey",
            str(d / "ca.key"), "-CAcreateserial", "-days", "1", "-out", str(d / f"{name}.pem"), "-extfile", str(ext))


@pytest.fixture
def two_namespaces():
    _need_netns()
    tag = uuid.uuid4().hex[:4]
    a, b, n = f"cmfmA{tag}", f"cmfmB{tag}", int(tag, 16) % 200 + 20
    ip_a, ip_b = f"10.77.{n}.1", f"10.77.{n}.2"
    try:
        _sh("ip", "netns", "add", a)
        _sh("ip", "netns", "add", b)
        _sh("ip", "link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}")
        _sh("ip", "link", "set", f"va{tag}", "netns", a)
        _sh("ip", "link", "set", f"vb{tag}", "netns", b)
        for ns, dev, ip in ((a, f"va{tag}", ip_a), (b, f"vb{tag}", ip_b)):
            _sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", dev)
            _sh("ip", "-n", ns, "link", "set", dev, "up")
            _sh("ip", "-n", ns, "link", "set", "lo", "up")
    except subprocess.CalledProcessError as exc:
        for ns in (a, b):
            _sh("ip", "netns", "del", ns, check=False)
        pytest.skip(f"cannot set up network namespaces: {exc.stderr.strip()}")
    yield a, b, ip_a
    for ns in (a, b):
        _sh("ip", "netns", "del", ns, check=False)


def test_a_two_namespace_run_with_tls_and_acl(two_namespaces, tmp_path):
    from bench.transport.security import role_config

    ns_a, ns_b, ip_a = two_namespaces
    _certs(tmp_path, ip_a)
    bench = f"sec{uuid.uuid4().hex[:4]}"
    ep = f"tls/{ip_a}:17999"
    files = {}
    for role in ("router", "node", "operator", "observer"):
        files[role] = tmp_path / f"{role}.json5"
        files[role].write_text(json.dumps(role_config(role, bench, ep, tmp_path / "ca.pem",
                                                      tmp_path / f"{role}.pem", tmp_path / f"{role}.key")))
    cfg = tmp_path / "bench.toml"
    # Table 2 open loop: this test is about the links' security, not the controller (a 36 s pre-test).
    cfg.write_text('[experiments]\nduration_s = 2.5\ndiscard_s = 0.5\n[experiments.table2]\nexcitation = "multisine"\n')
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = []

    def start(ns, argv):
        p = subprocess.Popen(["ip", "netns", "exec", ns, *argv], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        procs.append(p)
        return p

    try:
        start(ns_a, [PY, "-m", "bench.transport.router", "--bench", bench, "--zenoh-config", str(files["router"]),
                     "--listen", ep])
        for name in GRAPH.node_names:
            start(ns_b, [PY, "-m", "bench.nodes", name, "--bench", bench, "--zenoh-config", str(files["node"]),
                         "--config", str(cfg)])
        script = textwrap.dedent(f"""
            import json, sys
            from tests.bench.security_probe import operator_probe
            print("RESULT " + json.dumps(operator_probe({bench!r}, {str(cfg)!r}, {str(files['operator'])!r},
                                                        {str(files['observer'])!r}, {ep!r},
                                                        {str(files['node'])!r})), flush=True)
        """)
        r = subprocess.run(["ip", "netns", "exec", ns_b, PY, "-c", script], env=env, capture_output=True, text=True,
                           timeout=240)
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
        if not lines:
            for p in procs:
                p.terminate()
            outs = [p.communicate(timeout=20)[0][-1500:] for p in procs]
            raise AssertionError(r.stdout[-3000:] + r.stderr[-3000:] + "\n--- processes:\n" + "\n---\n".join(outs))
        res = json.loads(lines[-1][7:])
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    assert res["run"] == "done", res
    assert res["unauthenticated"] == "refused", res
    assert res["observer_subscribed"] > 0, res  # an observer may subscribe
    assert res["observer_put_delivered"] == 0, res  # ... but its puts are dropped
    assert res["node_put_delivered"] == 5, res  # (a node's reach the operator)
    print("two-namespace TLS+ACL probe:", res)
    assert res["observer_command"] == "refused", res  # ... and it cannot command
    assert res["observer_capture"] == 0, res  # ... nor capture commands
