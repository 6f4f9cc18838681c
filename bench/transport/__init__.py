"""The bench's transport: node processes talking over Eclipse Zenoh, like hardware does.

- :mod:`bench.transport.keys`: the key expressions ``cmfm/<bench>/<node>/<stream>`` and name checks.
- :mod:`bench.transport.codec`: sample blocks on the wire (header + little-endian float64), validation
  faults, order and gap checks.
- :mod:`bench.transport.session`: zenoh sessions with safe defaults (loopback, no multicast, short lease).
- :mod:`bench.transport.streams`: :class:`StreamPublisher` (back-pressure) and :class:`StreamSubscriber`
  (bounded FIFO, own thread, counters).
- :mod:`bench.transport.node`: :class:`Node` (liveliness, status and command queryables, signals) and
  the client calls (status, commands, shutdown).
- :mod:`bench.transport.launcher`: start/stop a bench's processes; :func:`down` stops one by name.
- :mod:`bench.transport.router`, :mod:`bench.transport.demo`: the rendezvous router and a synthetic
  stream node, both runnable with ``python -m``.

``docs/topics.md`` documents the keys and the payload for subscribers in other languages.
"""

from bench.transport.codec import Block, BlockError, Fault, Gap, StreamChecker, decode_block, encode_block
from bench.transport.launcher import LaunchError, Launcher, down, launch
from bench.transport.node import CommandError, Node, all_status, alive_nodes, call, get_status, shutdown_bench
from bench.transport.session import TransportParams, open_session, rendezvous_endpoint, session_config
from bench.transport.streams import StreamCounters, StreamPublisher, StreamSubscriber

__all__ = [
    "Block", "BlockError", "CommandError", "Fault", "Gap", "LaunchError", "Launcher", "Node", "StreamChecker",
    "StreamCounters", "StreamPublisher", "StreamSubscriber", "TransportParams", "all_status", "alive_nodes",
    "call", "decode_block", "down", "encode_block", "get_status", "launch", "open_session",
    "rendezvous_endpoint", "session_config", "shutdown_bench",
]
