"""Node commands of the ``bench`` CLI: one node, the whole bench up/down, tapping a stream.

* ``bench controller|platform|meter|estimator``: run one node process (the commands of
  :mod:`bench.nodes.entry`: ``--bench``, ``--connect``, ``--listen``, ``--zenoh-config``, ``--config``; ``--realtime`` for the
  platform);
* ``bench up``: the rendezvous router and the four nodes, in the foreground until Ctrl-C or
  ``bench down`` (``--rerun``: also show the streams in a live Rerun viewer);
* ``bench down``: stop a running bench by name;
* ``bench tap KEY``: rates, gaps, rejections and channel statistics of a stream.

Keys and payloads: ``docs/topics.md``.
"""

from __future__ import annotations

from pathlib import Path

import click

from bench.errors import RunFailed, needs, require
from bench.nodes.entry import NODE_COMMANDS
from bench.nodes.graph import GRAPH
from bench.options import (
    bench_option,
    config_option,
    duration_option,
    realtime_option,
    rerun_option,
    transport_options,
)


def register(cli: click.Group) -> None:
    """Add ``controller``, ``platform``, ``meter``, ``estimator``, ``up``, ``down``, ``tap`` and
    ``conformance`` to the ``bench`` group."""
    for cmd in (*NODE_COMMANDS, up_command, down_command, tap_command, conformance_command):
        cli.add_command(cmd)


@click.command("conformance")
@click.argument("node", type=click.Choice(GRAPH.node_names))
@bench_option
@config_option
@duration_option("Length of the test run [s] (default: the config's experiments.duration_s).")
@needs("zenoh")
def conformance_command(node: str, bench: str, config_path: Path | None, duration_s: float | None) -> None:
    """Check NODE of a running bench (the bench's own or a third party's) against the protocol: status,
    commands and error replies, one run's streams and headers, rejection of malformed blocks. One line per
    check; exits 1 if any fails. --config must be the bench's own (its stream rates)."""
    from bench.config import load_config
    from bench.lab.conformance import run_checks

    checks = run_checks(load_config(config_path), bench, node, duration_s, out=click.echo)
    failed = [c.name for c in checks if not c.ok]
    if failed:
        raise RunFailed(f"node {node} of bench {bench!r} fails {len(failed)} of {len(checks)} checks: "
                        f"{', '.join(failed)}")
    click.echo(f"node {node} of bench {bench!r} passes all {len(checks)} checks")


@click.command("up")
@bench_option
@config_option
@realtime_option("Pace the platform node at its sample clock (passed on as its --realtime).")
@rerun_option("Also show casing, sensors, Delta-phi and partial PSDs in a live Rerun viewer (loopback).")
@click.option("--log-dir", "log_dir", type=click.Path(file_okay=False, path_type=Path), default=None, metavar="DIR",
              help="Write each process's output to DIR/<node>.log (default: this terminal).")
@click.pass_context
@needs("zenoh")
def up_command(ctx: click.Context, bench: str, config_path: Path | None, realtime: bool, rerun_live: bool,
               log_dir: Path | None) -> None:
    """Start the rendezvous router and the four nodes; stay until Ctrl-C, `bench down` or a node exits."""
    from contextlib import ExitStack

    from bench.config import build, load_config
    from bench.lab.node_executor import node_argv
    from bench.nodes.common import NODE_NAMES, stream_rates
    from bench.transport.launcher import launch
    from bench.transport.session import TransportParams

    if rerun_live:
        require("rerun", f"{ctx.command_path} --rerun")
    cfg = load_config(config_path)
    params = build(TransportParams, cfg["transport"], "transport")
    stream_rates(cfg)  # a bad rate is a config error now, not a node that dies at start
    path = None if config_path is None else config_path.resolve()
    # A LaunchError (port in use, a node that does not come up) is a failed run: bench.errors says so.
    bench_procs = launch({n: node_argv(n, bench, path, realtime) for n in NODE_NAMES}, bench, params=params,
                         log_dir=log_dir)
    with bench_procs, ExitStack() as stack:
        click.echo(f"bench {bench!r} up: router on {bench_procs.rendezvous}; nodes "
                   + ", ".join(f"{p.name} (pid {p.proc.pid})" for p in bench_procs.processes))
        if rerun_live:
            from bench.nodes.rerun_bridge import RerunBridge

            try:
                from bench.config import rerun_params
                from bench.transport.streams import bench_subscriber

                stack.enter_context(RerunBridge(bench_subscriber(bench_procs.session, bench), bench,
                                                stream_rates(cfg), rerun_params(cfg)))
            except RuntimeError as exc:  # no viewer possible (no display, nothing to connect to)
                click.echo(f"bench up: {exc}; running without Rerun", err=True)
        click.echo(f"stop with Ctrl-C or `bench down --bench {bench}`")
        try:
            supervise(bench_procs, bench)
        except KeyboardInterrupt:
            click.echo("stopping")
            return
    click.echo(f"bench {bench!r} down")


def supervise(bench_procs, bench: str) -> None:
    """Keep a bench up: a node that dies is restarted once (one line); a second death, the router's, or a
    restart that fails stops the bench (RunFailed, one line). Returns when every process stopped cleanly
    (``bench down``)."""
    from bench.transport.keys import ROUTER_NODE
    from bench.transport.launcher import LaunchError

    restarted: set[str] = set()
    while True:
        exited = bench_procs.wait()
        if all(p.proc.returncode == 0 for p in exited):  # cmd/shutdown: the bench is going down
            return
        for p in exited:
            if p.proc.returncode == 0:
                continue
            if p.name == ROUTER_NODE or p.name in restarted:
                again = " again" if p.name in restarted else ""
                raise RunFailed(f"bench {bench!r} stopped: {p.describe_exit()}{again}")
            try:
                new = bench_procs.restart(p.name)
                bench_procs.wait_ready([p.name])
            except LaunchError as exc:
                raise RunFailed(f"bench {bench!r} stopped: {p.describe_exit()}; restart failed: {exc}") from None
            restarted.add(p.name)
            click.echo(f"bench {bench!r}: {p.describe_exit()}; restarted once (pid {new.proc.pid})", err=True)


@click.command("down")
@bench_option
@config_option
@transport_options
@needs("zenoh")
def down_command(bench: str, config_path: Path | None, connect: tuple[str, ...], listen: tuple[str, ...],
                 zenoh_config: Path | None) -> None:
    """Stop a running bench: cmd/shutdown to every node, the router last (none running: nothing to do)."""
    from bench.config import transport_params

    from bench.transport.launcher import down

    # A CommandError (nodes still alive after the timeout) is a failed run: bench.errors says so.
    stopped = down(bench, params=transport_params(config_path), connect=list(connect) or None, listen=list(listen) or None,
                   config_file=zenoh_config)
    click.echo(f"bench {bench!r}: " + (f"stopped {', '.join(sorted(stopped))}" if stopped else "nothing running"))


@click.command("tap")
@click.argument("key")
@duration_option("Stop after S seconds (default: Ctrl-C).")
@click.option("--max-blocks", "max_blocks", type=click.IntRange(min=1), default=None,
              help="Stop after this many blocks.")
@transport_options
@config_option
@needs("zenoh")
def tap_command(key: str, duration_s: float | None, max_blocks: int | None, connect: tuple[str, ...],
                listen: tuple[str, ...], zenoh_config: Path | None, config_path: Path | None) -> None:
    """Watch the stream(s) KEY, e.g. cmfm/default/meter/sensors or 'cmfm/default/**'."""
    from bench.cli.tap import tap
    from bench.transport import keys
    from bench.config import transport_params

    if keys.bench_of(key) is None and not connect and zenoh_config is None:
        raise click.BadParameter(f"{key!r} names no bench (cmfm/<bench>/...): give --connect ENDPOINT",
                                 param_hint="KEY")
    tap(key, list(connect) or None, duration_s, max_blocks, click.echo, params=transport_params(config_path),
        listen=list(listen) or None, config_file=zenoh_config)
