"""A synthetic stream node: ``python -m bench.transport.demo --bench NAME [options]``.

Publishes sine waves as blocks on ``cmfm/<bench>/<node>/<stream>`` so the transport, ``bench tap``
and other-language subscribers can be tried without the physics; the tests use it as the publisher
process, with fault injection (``--skip-seq``). Channel ``k`` carries ``(k + 1) * sin(2 pi f t)``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Sequence

import numpy as np

from bench.transport.node import Node
from bench.transport.session import add_transport_arguments, params_from_args


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.transport.demo", description=__doc__.split("\n")[0])
    add_transport_arguments(parser)
    parser.add_argument("--node", default="demo", help="node name")
    parser.add_argument("--stream", default="signal", help="stream name")
    parser.add_argument("--channels", default="a,b", help="comma-separated channel names")
    parser.add_argument("--fs", type=float, default=1000.0, help="sample rate [Hz]")
    parser.add_argument("--freq", type=float, default=10.0, help="sine frequency [Hz]")
    parser.add_argument("--block", type=int, default=100, help="samples per block")
    parser.add_argument("--blocks", type=int, default=0, help="blocks to publish (0: until stopped)")
    parser.add_argument("--rate", type=float, default=0.0, help="blocks per second (0: as fast as possible)")
    parser.add_argument("--wait-matching", type=float, default=0.0, metavar="S",
                        help="wait up to S s for a subscriber before publishing")
    parser.add_argument("--skip-seq", type=int, action="append", default=[], metavar="K",
                        help="fault injection: do not send block K (repeatable)")
    parser.add_argument("--mode", default=None, choices=("peer", "client"), help="zenoh mode (default: config)")
    parser.add_argument("--linger", action="store_true", help="stay alive after the last block until stopped")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    params = params_from_args(args)
    channels = [c for c in args.channels.split(",") if c]
    gains = np.arange(1, len(channels) + 1, dtype=float)[:, None]
    with Node(args.bench, args.node, params, mode=args.mode, connect=args.connect, listen=args.listen,
              config_file=args.zenoh_config) as node:
        pub = node.publisher(args.stream, channels, ["1"] * len(channels), args.fs, meta={"tag": "demo"})
        if args.wait_matching > 0 and not pub.wait_matching(args.wait_matching):
            print(f"demo: error: no subscriber on {pub.key} within {args.wait_matching} s", file=sys.stderr)
            return 1
        node.set_state("publishing")
        skip = set(args.skip_seq)
        k = 0
        longest_put = 0.0
        t_start = time.monotonic()
        while not node.stopping and (args.blocks == 0 or k < args.blocks):
            t = (pub.next_sample + np.arange(args.block)) / args.fs
            data = gains * np.sin(2 * np.pi * args.freq * t)
            if k in skip:  # advance seq and first_sample without sending: a gap for the subscribers
                pub.seq += 1
                pub.next_sample += args.block
            else:
                t_put = time.monotonic()
                pub.put(data)
                longest_put = max(longest_put, time.monotonic() - t_put)
            k += 1
            if args.rate > 0:
                delay = t_start + k / args.rate - time.monotonic()
                if delay > 0:
                    node.wait(delay)
        node.set_state("done")
        print(f"demo: published {pub.blocks} blocks on {pub.key} in {time.monotonic() - t_start:.3f} s "
              f"(longest put {longest_put:.3f} s)", flush=True)
        if args.linger:
            node.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
