"""Zenoh sessions with the bench's safe defaults.

The bench is a star: one rendezvous *router* (:mod:`bench.transport.router`, started by the launcher)
listens on the rendezvous endpoint (loopback by default) and every node, tool and the launcher is a
zenoh *client* of it (``transport.node_mode``; ``"peer"`` is possible: each peer then listens on its
own ``tcp/127.0.0.1:0`` too). Multicast scouting is off (it does not work on a loopback-only host and
would reach other machines). The link lease (``transport.lease_ms``, 10 s) is long enough to survive a
loaded host; hung processes are found by the heartbeat watchdog of :mod:`bench.lab.node_executor`, a
killed one at once (its liveliness token goes).

For a bench spread over several machines, the router listens on a LAN address and the nodes connect to
it (``connect``/``listen`` overrides), or a Zenoh JSON5 config file is given, which is then used as is
apart from the explicit ``mode``/``listen``/``connect`` overrides.
"""

from __future__ import annotations

import argparse
import json
import os
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path

import zenoh

from bench.transport import keys
from bench.transport.params import TransportParams

MODES = ("peer", "router", "client")

ZIDS_ENV = "CMFM_ZIDS"
"""Set by the launcher for its children: JSON ``{process name: zenoh id}`` of the bench's own processes."""


def new_zid() -> str:
    """A random zenoh id (32 lowercase hex digits, no leading zero: zenoh refuses those)."""
    import secrets

    return "%x" % (secrets.randbits(127) | (1 << 127))


def bench_zids() -> dict[str, str]:
    """The zenoh ids the launcher assigned to the bench's processes (:data:`ZIDS_ENV`; {} when not set)."""
    raw = os.environ.get(ZIDS_ENV, "")
    if not raw:
        return {}
    try:
        zids = json.loads(raw)
    except json.JSONDecodeError:
        raise ValueError(f"${ZIDS_ENV} is not JSON: {raw[:80]!r}") from None
    if not isinstance(zids, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in zids.items()):
        raise ValueError(f"${ZIDS_ENV} must be a JSON object of names to zenoh ids, got {raw[:80]!r}")
    return zids


def identity_acl(bench: str, zids: Mapping[str, str]) -> dict:
    """The router's access control of a launched bench on loopback: under ``cmfm/<bench>/``, only node
    ``n``'s session (zenoh id ``zids[n]``) may put on ``cmfm/<bench>/<n>/*`` or declare queryables under
    ``cmfm/<bench>/<n>/``; every other session's puts and queryables there are dropped by the router.
    Subscribing and querying stay open to every local client (observers, ``bench down``)."""
    root = keys.bench_root(bench)
    nodes = {n: z for n, z in zids.items() if n != keys.ROUTER_NODE}
    rules = [{"id": "foreign", "messages": ["put", "delete", "declare_queryable"], "flows": ["ingress"],
              "permission": "deny", "key_exprs": [f"{root}/**"]}]
    subjects = [{"id": "anyone", "link_protocols": list(ANY_LINK)}]
    policies = [{"rules": ["foreign"], "subjects": ["anyone"]}]
    for n, zid in sorted(nodes.items()):
        rules.append({"id": f"own-{n}", "messages": ["put", "delete", "declare_queryable"], "flows": ["ingress"],
                      "permission": "allow", "key_exprs": [f"{root}/{n}/*", f"{root}/{n}/**"]})
        subjects.append({"id": f"node-{n}", "zids": [zid]})
        policies.append({"rules": [f"own-{n}"], "subjects": [f"node-{n}"]})
    return {"enabled": True, "default_permission": "allow", "rules": rules, "subjects": subjects,
            "policies": policies}


def _is_loopback(endpoint: str) -> bool:
    """Whether a zenoh endpoint (``proto/host:port[#...]``) listens on loopback only."""
    import ipaddress

    addr = endpoint.split("/", 1)[-1].split("#", 1)[0]
    host = addr.rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: may resolve to anything


def exposure_error(conf: zenoh.Config) -> str | None:
    """Why a router with ``conf`` must not start: it listens on a non-loopback address without zenoh
    authentication (user/password, or TLS with mutual authentication on every such endpoint). None if fine."""
    listen = json.loads(conf.get_json("listen/endpoints")) or []
    if isinstance(listen, dict):  # per-mode form {"router": [...], ...}
        listen = listen.get("router", [])
    exposed = [ep for ep in listen if not _is_loopback(ep)]
    if not exposed:
        return None
    if json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file")):
        return None
    mtls = json.loads(conf.get_json("transport/link/tls/enable_mtls")) is True
    if mtls and all(ep.split("/", 1)[0] in ("tls", "quic") for ep in exposed):
        return None
    return (f"the router would listen on {', '.join(exposed)} (not loopback) without authentication: give a "
            f"--zenoh-config with transport/auth/usrpwd or mutual TLS (docs/topics.md, Security), or --insecure")


ANY_LINK = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial", "vsock")
"""Link protocols of the subject "anyone" of :func:`identity_acl` (every link zenoh knows)."""


def add_transport_arguments(parser: argparse.ArgumentParser) -> None:
    """The transport options of the stand-alone entry points (router, demo): ``--bench --connect ...``."""
    parser.add_argument("--bench", default="default", help="bench name (first chunk of every key after cmfm/)")
    parser.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                        help="zenoh endpoint to connect to (repeatable; default: the rendezvous endpoint)")
    parser.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                        help="zenoh endpoint to listen on (repeatable; default: tcp/127.0.0.1:0)")
    parser.add_argument("--zenoh-config", default=None, metavar="FILE",
                        help="Zenoh JSON5 config file used instead of the safe defaults")
    parser.add_argument("--transport", default=None, metavar="JSON",
                        help="[transport] parameters as JSON (TransportParams.to_json; default: the defaults)")


def params_from_args(args: argparse.Namespace) -> TransportParams:
    """The :class:`TransportParams` of :func:`add_transport_arguments`' ``--transport`` (default: defaults)."""
    return TransportParams.from_json(args.transport) if args.transport else TransportParams()


def rendezvous_endpoint(params: TransportParams, bench: str) -> str:
    """The rendezvous endpoint of ``bench``: ``params.rendezvous`` or one derived from the name.

    The derived port is ``rendezvous_base_port + crc32(bench) % rendezvous_port_span`` on 127.0.0.1, so
    every process of a bench finds it from the name alone and benches with other names (almost always)
    get another router.
    """
    keys.check_name(bench, "bench name")
    if params.rendezvous:
        return params.rendezvous
    port = params.rendezvous_base_port + zlib.crc32(bench.encode("utf-8")) % params.rendezvous_port_span
    return f"tcp/127.0.0.1:{port}"


_logging_started = False


def init_logging(params: TransportParams) -> None:
    """Start zenoh's logging once per process at ``params.zenoh_log`` unless ``RUST_LOG`` says otherwise."""
    global _logging_started
    if not _logging_started:
        zenoh.init_log_from_env_or(params.zenoh_log)
        _logging_started = True


def session_config(
    params: TransportParams,
    bench: str,
    *,
    mode: str = "client",
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    config_file: str | Path | None = None,
    connect_timeout_ms: int | None = None,
    zid: str | None = None,
    data_path: bool = False,
) -> zenoh.Config:
    """The zenoh configuration of one bench process.

    Parameters
    ----------
    params : TransportParams
        The ``[transport]`` section.
    bench : str
        Bench name (gives the derived rendezvous endpoint).
    mode : {"client", "peer", "router"}
        ``"client"`` (nodes by default, tools): talks only to the router, which serves the whole bench.
        ``"peer"``: also listens on ``params.listen`` and links directly to the other peers (observed:
        a liveliness query right after opening a peer session can miss nodes whose direct link is not
        up yet). ``"router"``: the rendezvous process, listening on the rendezvous endpoint.
    connect, listen : sequence of str, optional
        Override the endpoints (``--connect``/``--listen``). Defaults: a peer connects to the rendezvous
        endpoint and listens on ``params.listen``; a router listens on the rendezvous endpoint.
    config_file : path, optional
        A Zenoh JSON5 config file used as the base instead of the safe defaults: only ``mode`` and the
        explicitly given ``connect``/``listen`` are applied on top of it.
    connect_timeout_ms : int, optional
        How long a client's open waits for the router (default ``params.connect_timeout_ms``).
    zid : str, optional
        The session's zenoh id (the launcher assigns one to each process of the bench, :data:`ZIDS_ENV`).
        A router started with :data:`ZIDS_ENV` set enforces :func:`identity_acl`.
    data_path : bool
        A session on the bench's private data router (loopback, one host): it takes shared-memory blocks
        when ``params.data_shared_memory`` (:mod:`bench.transport.shm`); zenoh's implicit optimisation
        stays as ``params.shared_memory`` says.
    """
    conf = _session_config(params, bench, mode=mode, connect=connect, listen=listen, config_file=config_file,
                           connect_timeout_ms=connect_timeout_ms)
    if data_path and params.data_shared_memory:
        conf.insert_json5("transport/shared_memory/enabled", "true")
        conf.insert_json5("transport/shared_memory/transport_optimization/enabled", json.dumps(params.shared_memory))
    if zid:
        conf.insert_json5("id", json.dumps(zid))
    zids = bench_zids()
    if mode == "router" and zids:
        conf.insert_json5("access_control", json.dumps(identity_acl(bench, zids)))
    return conf


def _session_config(params: TransportParams, bench: str, *, mode: str, connect: Sequence[str] | None,
                    listen: Sequence[str] | None, config_file: str | Path | None,
                    connect_timeout_ms: int | None) -> zenoh.Config:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    rendezvous = rendezvous_endpoint(params, bench)
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise ValueError(f"zenoh config file {str(path)!r} does not exist")
        conf = zenoh.Config.from_file(str(path))
        conf.insert_json5("mode", json.dumps(mode))
        if connect is not None:
            conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
        if listen is not None:
            conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
        return conf
    if mode == "router":
        connect_eps = list(connect) if connect is not None else []
        listen_eps = list(listen) if listen is not None else [rendezvous]
    else:
        connect_eps = list(connect) if connect is not None else [rendezvous]
        own = list(params.listen) if mode == "peer" else []  # a client talks only to its router
        listen_eps = list(listen) if listen is not None else own
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("connect/endpoints", json.dumps(connect_eps))
    conf.insert_json5("listen/endpoints", json.dumps(listen_eps))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/link/tx/lease", json.dumps(params.lease_ms))
    conf.insert_json5("transport/link/tx/keep_alive", json.dumps(params.keep_alive))
    conf.insert_json5("transport/link/rx/max_message_size", json.dumps(params.max_block_bytes))
    conf.insert_json5("transport/link/tx/queue/congestion_control/block/wait_before_close",
                      json.dumps(params.block_wait_before_close_us))
    conf.insert_json5("transport/shared_memory/enabled", json.dumps(params.shared_memory))
    if mode == "router":
        # Read-only admin space: a node's flush (Node.flush) queries it behind its last blocks.
        conf.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    if mode == "client":
        timeout = params.connect_timeout_ms if connect_timeout_ms is None else connect_timeout_ms
        conf.insert_json5("connect/timeout_ms", json.dumps(int(timeout)))
    return conf


def open_session(
    params: TransportParams,
    bench: str,
    *,
    mode: str = "client",
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    config_file: str | Path | None = None,
    connect_timeout_ms: int | None = None,
    zid: str | None = None,
    data_path: bool = False,
) -> zenoh.Session:
    """Open a zenoh session configured by :func:`session_config`; use it as ``with open_session(...) as s:``.

    Raises
    ------
    RuntimeError
        naming the endpoints, if zenoh cannot open the session (e.g. the listen port is taken).
    """
    init_logging(params)
    conf = session_config(params, bench, mode=mode, connect=connect, listen=listen, config_file=config_file,
                          connect_timeout_ms=connect_timeout_ms, zid=zid, data_path=data_path)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise RuntimeError(f"cannot open a zenoh {mode} session (listen {conf.get_json('listen/endpoints')}, "
                           f"connect {conf.get_json('connect/endpoints')}): {exc}") from exc
