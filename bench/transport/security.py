"""Zenoh configs of the bench's roles across machines: mutual TLS and access control.

``role_config(role, bench, endpoint, ca, cert, key)`` is the JSON (valid JSON5) config of one process,
to write to a file and give as ``--zenoh-config`` (router, nodes) or ``[transport]``-less tools:

* ``router``: listens on ``endpoint`` (``tls/<address>:<port>``), requires a client certificate signed
  by ``ca`` (mutual TLS: a client without one is refused at the handshake) and enforces the roles by
  the certificate's common name (``access_control``, default deny):

  - ``node``: publishes, subscribes, serves and queries under ``cmfm/<bench>/`` (and queries the
    router's admin space, for :meth:`bench.transport.node.Node.flush`);
  - ``operator``: sends commands and status queries, subscribes, watches liveliness; cannot publish,
    serve (capture) commands or declare tokens;
  - ``observer``: subscribes and watches liveliness only: its puts, queries and queryables are dropped.

* ``node``, ``operator``, ``observer``: a client of the router with that role's certificate.

Certificates: one CA; the router's certificate names its address (``subjectAltName=IP:...``); each
client's common name is its role. ``tests/bench/test_security.py`` makes them with ``openssl``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

ROLES = ("router", "node", "operator", "observer")
ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply", "liveliness_token",
                "declare_liveliness_subscriber", "liveliness_query"]


def _rule(rid: str, messages: list[str], flows: list[str], key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": flows, "permission": "allow", "key_exprs": key_exprs}


def access_control(bench: str) -> dict[str, Any]:
    """The router's rules of the three client roles (module docstring)."""
    root = f"cmfm/{bench}/**"
    watch_in = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
    to_client = ["put", "delete", "reply", "liveliness_token", "declare_subscriber", "declare_queryable"]
    rules = [
        _rule("node", ALL_MESSAGES, ["ingress", "egress"], [root, "@/**"]),
        _rule("operator-in", [*watch_in, "query"], ["ingress"], [root]),
        _rule("observer-in", watch_in, ["ingress"], [root]),
        _rule("to-client", to_client, ["egress"], [root]),
    ]
    subjects = [{"id": role, "cert_common_names": [role]} for role in ("node", "operator", "observer")]
    policies = [{"rules": ["node"], "subjects": ["node"]},
                {"rules": ["operator-in", "to-client"], "subjects": ["operator"]},
                {"rules": ["observer-in", "to-client"], "subjects": ["observer"]}]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def role_config(role: str, bench: str, endpoint: str, ca: str | Path, cert: str | Path, key: str | Path,
                *, lease_ms: int = 1000) -> dict[str, Any]:
    """The zenoh config of ``role`` (module docstring); ValueError for an unknown role."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
    tls: dict[str, Any] = {"root_ca_certificate": str(ca), "enable_mtls": True}
    conf: dict[str, Any] = {
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tx": {"lease": lease_ms}, "tls": tls}, "shared_memory": {"enabled": False}},
    }
    if role == "router":
        tls.update(listen_private_key=str(key), listen_certificate=str(cert))
        conf.update(mode="router", listen={"endpoints": [endpoint]}, connect={"endpoints": []},
                    access_control=access_control(bench),
                    adminspace={"enabled": True, "permissions": {"read": True, "write": False}})
    else:
        tls.update(connect_private_key=str(key), connect_certificate=str(cert))
        conf.update(mode="client", connect={"endpoints": [endpoint], "timeout_ms": 10000}, listen={"endpoints": []})
    return conf
