"""The bench's Zenoh key expressions: the one place that builds and parses them.

Layout (see ``docs/topics.md``)::

    cmfm/<bench>/<node>/<stream>          sample stream (blocks, see bench.transport.codec)
    cmfm/<bench>/<node>/monitor/<stream>  its monitor-rate copy for observers (decimated, best effort)
    cmfm/<bench>/<node>/status            queryable: JSON status of the node
    cmfm/<bench>/<node>/cmd/<command>     queryable: JSON command, JSON reply
    cmfm/<bench>/<node>/alive             liveliness token while the node runs
    cmfm/<bench>/<node>/heartbeat         tiny put every 0.1 s while the node runs (hung-node watchdog)

The bench name comes first after the prefix so that two benches on one machine (or one network) never
see each other's data: every subscription and query of a bench is under ``cmfm/<bench>/``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "cmfm"
ALIVE = "alive"
STATUS = "status"
CMD = "cmd"
HEARTBEAT = "heartbeat"
MONITOR = "monitor"
"""Chunk before a stream name in the key of the stream's monitor-rate copy."""
RESERVED = frozenset({ALIVE, STATUS, CMD, HEARTBEAT})
"""Last chunks with a meaning of their own: not usable as stream names."""

ROUTER_NODE = "router"
"""Node name of the rendezvous router process started by the launcher."""

# Characters with a meaning in key expressions (chunk separator, wildcards, DSL, selector) and
# whitespace/control characters, which would make keys awkward in shells and logs.
_FORBIDDEN = re.compile(r"[/*$#?\s\x00-\x1f\x7f]")


def check_name(name: str, what: str = "name") -> str:
    """Return ``name`` if it is usable as one key chunk (bench, node, stream or command name).

    Raises
    ------
    ValueError
        naming ``what`` and the value, if ``name`` is empty, not a string, contains one of
        ``/ * $ # ?`` or whitespace, or starts with ``@`` (zenoh's reserved admin chunks).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what} must be a non-empty string, got {name!r}")
    bad = _FORBIDDEN.search(name)
    if bad:
        raise ValueError(f"{what} {name!r} contains the forbidden character {bad.group()!r}")
    if name.startswith("@"):
        raise ValueError(f"{what} {name!r} must not start with '@' (reserved by zenoh)")
    return name


def check_stream(name: str) -> str:
    """:func:`check_name` for a stream name, also rejecting the reserved names ``alive status cmd``."""
    check_name(name, "stream name")
    if name in RESERVED:
        raise ValueError(f"stream name {name!r} is reserved (reserved: {', '.join(sorted(RESERVED))})")
    return name


def bench_root(bench: str) -> str:
    """``cmfm/<bench>``."""
    return f"{PREFIX}/{check_name(bench, 'bench name')}"


def node_root(bench: str, node: str) -> str:
    """``cmfm/<bench>/<node>``."""
    return f"{bench_root(bench)}/{check_name(node, 'node name')}"


def stream(bench: str, node: str, name: str) -> str:
    """Key of a sample stream: ``cmfm/<bench>/<node>/<name>``."""
    return f"{node_root(bench, node)}/{check_stream(name)}"


def monitor_stream(bench: str, node: str, name: str) -> str:
    """Key of a stream's monitor-rate copy: ``cmfm/<bench>/<node>/monitor/<name>``."""
    return f"{node_root(bench, node)}/{MONITOR}/{check_stream(name)}"


def monitor_of(key: str) -> str:
    """The monitor-rate key of the stream key ``cmfm/<bench>/<node>/<name>``."""
    p = parse(key)
    if p.kind != "stream":
        raise ValueError(f"key {key!r} is not a sample stream's key")
    return monitor_stream(p.bench, p.node, p.name)


def status(bench: str, node: str) -> str:
    """Key of a node's status queryable: ``cmfm/<bench>/<node>/status``."""
    return f"{node_root(bench, node)}/{STATUS}"


def command(bench: str, node: str, name: str) -> str:
    """Key of a node's command queryable: ``cmfm/<bench>/<node>/cmd/<name>``."""
    return f"{node_root(bench, node)}/{CMD}/{check_name(name, 'command name')}"


def commands(bench: str, node: str) -> str:
    """Key expression a node's command queryable is declared on: ``cmfm/<bench>/<node>/cmd/*``."""
    return f"{node_root(bench, node)}/{CMD}/*"


def alive(bench: str, node: str) -> str:
    """Liveliness token of a node: ``cmfm/<bench>/<node>/alive``."""
    return f"{node_root(bench, node)}/{ALIVE}"


def heartbeat(bench: str, node: str) -> str:
    """Heartbeat of a node: ``cmfm/<bench>/<node>/heartbeat``."""
    return f"{node_root(bench, node)}/{HEARTBEAT}"


def all_heartbeats(bench: str) -> str:
    """Key expression matching every node's heartbeat of one bench: ``cmfm/<bench>/*/heartbeat``."""
    return f"{bench_root(bench)}/*/{HEARTBEAT}"


def all_alive(bench: str) -> str:
    """Key expression matching every node's liveliness token of one bench: ``cmfm/<bench>/*/alive``."""
    return f"{bench_root(bench)}/*/{ALIVE}"


def all_commands(bench: str, name: str) -> str:
    """Key expression reaching command ``name`` on every node of a bench: ``cmfm/<bench>/*/cmd/<name>``."""
    return f"{bench_root(bench)}/*/{CMD}/{check_name(name, 'command name')}"


def all_status(bench: str) -> str:
    """Key expression reaching every node's status queryable: ``cmfm/<bench>/*/status``."""
    return f"{bench_root(bench)}/*/{STATUS}"


def everything(bench: str) -> str:
    """Key expression matching every stream of a bench: ``cmfm/<bench>/**``."""
    return f"{bench_root(bench)}/**"


@dataclass(frozen=True)
class KeyParts:
    """A parsed bench key: ``kind`` is ``"stream"``, ``"monitor"``, ``"status"``, ``"cmd"``, ``"alive"`` or
    ``"heartbeat"``."""

    bench: str
    node: str
    kind: str
    name: str = ""
    """The stream or command name ("" for status and alive)."""


def parse(key: str) -> KeyParts:
    """Split a concrete bench key into its parts.

    Raises
    ------
    ValueError
        if ``key`` is not ``cmfm/<bench>/<node>/...`` with valid names.
    """
    parts = str(key).split("/")
    if len(parts) < 4 or parts[0] != PREFIX:
        raise ValueError(f"key {key!r} is not of the form {PREFIX}/<bench>/<node>/<stream>")
    _, bench, node, *rest = parts
    check_name(bench, "bench name")
    check_name(node, "node name")
    if rest == [ALIVE]:
        return KeyParts(bench, node, "alive")
    if rest == [STATUS]:
        return KeyParts(bench, node, "status")
    if rest == [HEARTBEAT]:
        return KeyParts(bench, node, "heartbeat")
    if len(rest) == 2 and rest[0] == MONITOR:
        return KeyParts(bench, node, "monitor", check_stream(rest[1]))
    if len(rest) == 2 and rest[0] == CMD:
        return KeyParts(bench, node, "cmd", check_name(rest[1], "command name"))
    if len(rest) == 1:
        return KeyParts(bench, node, "stream", check_stream(rest[0]))
    raise ValueError(f"key {key!r} has an unknown layout after {PREFIX}/{bench}/{node}/")


def stream_label(key: str) -> str:
    """What a block on ``key`` must say it is (header ``stream``): ``"<node>/<name>"`` for a bench stream
    key ``cmfm/<bench>/<node>/<name>``, ``"<node>/monitor/<name>"`` for its monitor-rate copy, the key itself
    for any other key."""
    parts = str(key).split("/")
    if len(parts) == 4 and parts[0] == PREFIX:
        return f"{parts[2]}/{parts[3]}"
    if len(parts) == 5 and parts[0] == PREFIX and parts[3] == MONITOR:
        return f"{parts[2]}/{MONITOR}/{parts[4]}"
    return str(key)


def bench_of(key_expr: str) -> str | None:
    """The bench name of a key expression, or None when that chunk is a wildcard or the key is foreign."""
    parts = str(key_expr).split("/")
    if len(parts) < 2 or parts[0] != PREFIX:
        return None
    try:
        return check_name(parts[1], "bench name")
    except ValueError:
        return None
