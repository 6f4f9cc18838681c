"""The rendezvous router: ``python -m bench.transport.router --bench NAME [--listen EP ...]``.

No zenoh router binary comes with pip or apt, so the launcher runs this small Python process: a zenoh
session in mode ``"router"`` listening on the bench's rendezvous endpoint
(:func:`bench.transport.session.rendezvous_endpoint`). Every node connects to it and learns the other
nodes' listeners from it. It is also an ordinary bench node named ``router`` (liveliness token,
``status``, ``cmd/shutdown``), so ``bench down`` stops it like the others. On its own, it serves a
bench spread over several machines: run it on one of them with ``--listen tcp/<LAN address>:<port>``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from bench.transport import keys
from bench.transport.node import Node
from bench.transport.session import (
    add_transport_arguments,
    bench_zids,
    exposure_error,
    params_from_args,
    rendezvous_endpoint,
    session_config,
)


def access_control_kind(conf) -> str:
    """What the router enforces, for its status (tools such as the conformance kit read it):
    ``"identities"`` (the launcher's per-process zenoh ids, :func:`bench.transport.session.identity_acl`),
    ``"config"`` (an access_control section of a zenoh config file, e.g. TLS roles) or ``"none"``."""
    if conf.get_json("access_control/enabled") != "true":
        return "none"
    return "identities" if bench_zids() else "config"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.transport.router", description=__doc__.split("\n")[0])
    add_transport_arguments(parser)
    parser.add_argument("--insecure", action="store_true",
                        help="listen on a non-loopback address without zenoh authentication (anyone who reaches "
                             "the port can publish, subscribe and command)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    params = params_from_args(args)
    listen = args.listen or [rendezvous_endpoint(params, args.bench)]
    try:
        conf = session_config(params, args.bench, mode="router", connect=args.connect, listen=listen,
                              config_file=args.zenoh_config)
        problem = exposure_error(conf)
    except ValueError as exc:
        print(f"router: error: {exc}", file=sys.stderr)
        return 2
    if problem and not args.insecure:
        print(f"router: error: {problem}", file=sys.stderr)
        return 2
    if problem:
        logging.getLogger(__name__).warning("--insecure: %s", problem.split(": give")[0])
    try:
        with Node(args.bench, keys.ROUTER_NODE, params, mode="router", connect=args.connect, listen=listen,
                  config_file=args.zenoh_config) as node:
            node.set_state("routing")
            enforced = access_control_kind(conf)
            node.status_fn = lambda: {"access_control": enforced}
            logging.getLogger(__name__).info("router of bench %r listening on %s", args.bench, ", ".join(listen))
            node.wait()
    except RuntimeError as exc:  # cannot listen (port taken) and the like: one line, exit 2
        print(f"router: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
