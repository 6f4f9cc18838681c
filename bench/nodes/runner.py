"""Opening a node process: config, logging, the zenoh :class:`~bench.transport.node.Node`."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from bench.config import build, load_config
from bench.nodes.common import configure_logging, stream_rates
from bench.nodes.graph import StreamRates
from bench.transport.node import Node
from bench.transport.session import TransportParams
from dsp_kernels import compiled


@contextmanager
def open_node(name: str, bench: str, connect: list[str] | None, listen: list[str] | None,
              zenoh_config: str | None, config: str | None, *, compiled_kernels: bool = False
              ) -> Iterator[tuple[Node, StreamRates]]:
    """``with open_node(...) as (node, rates):`` a bench node with the transport and stream rates of
    ``config`` (a TOML file overriding the defaults; None: the defaults).

    A node whose stages run the compiled kernels (``compiled_kernels``) loads numba's machinery first
    (:func:`dsp_kernels.compiled.warm_up`), before it is seen alive, so its first run does not stall on it;
    the others never load it (it would cost them ~30-40 MiB of peak memory for nothing)."""
    configure_logging(name)
    cfg = load_config(config)
    params = build(TransportParams, cfg["transport"], "transport")
    rates = stream_rates(cfg)
    if compiled_kernels:
        compiled.warm_up()
    with Node(bench, name, params, connect=connect or None, listen=listen or None,
              config_file=zenoh_config) as node:
        yield node, rates
