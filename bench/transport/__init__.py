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

- :mod:`bench.transport.params`: the ``[transport]`` parameters (no zenoh import: config tools load it).
- :mod:`bench.transport.protocol`: run states, the reply envelope, the query server, dataclass <-> JSON.

Nothing is imported here, so that importing the parameters does not need zenoh.

``docs/topics.md`` documents the keys and the payload for subscribers in other languages.
"""
