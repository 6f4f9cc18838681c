"""Node commands of the ``bench`` CLI: one node, the whole bench up/down, tapping a stream.

* ``bench platform|meter|estimator``: run one node process (``--bench``, ``--connect``, ``--listen``,
  ``--zenoh-config``, ``--config``, ``--realtime``);
* ``bench up``: the rendezvous router and the three nodes, in the foreground until Ctrl-C or
  ``bench down`` (``--rerun``: also show the streams in a live Rerun viewer);
* ``bench down``: stop a running bench by name;
* ``bench tap KEY``: rates, gaps, rejections and channel statistics of a stream.

Keys and payloads: ``docs/topics.md``.
"""

from __future__ import annotations

from pathlib import Path

import click

from bench.nodes.common import NODE_NAMES


def register(cli: click.Group) -> None:
    """Add ``platform``, ``meter``, ``estimator``, ``up``, ``down`` and ``tap`` to the ``bench`` group."""
    for cmd in (platform_command, meter_command, estimator_command, up_command, down_command, tap_command):
        cli.add_command(cmd)


def _transport_options(fn):
    for opt in reversed((
        click.option("--bench", "bench", default="default", show_default=True,
                     help="Bench name: the first key chunk after cmfm/ (benches with other names never meet)."),
        click.option("--connect", "connect", multiple=True, metavar="ENDPOINT",
                     help="Zenoh endpoint to connect to (repeatable; default: the bench's rendezvous router)."),
        click.option("--listen", "listen", multiple=True, metavar="ENDPOINT",
                     help="Zenoh endpoint to listen on (repeatable; default: none, a client of the router)."),
        click.option("--zenoh-config", "zenoh_config", type=click.Path(dir_okay=False, exists=True), default=None,
                     help="Zenoh JSON5 config file used instead of the safe loopback defaults."),
        click.option("--config", "config_path", type=click.Path(dir_okay=False, exists=True), default=None,
                     help="Bench TOML config overriding the defaults (transport, stream rates)."),
    )):
        fn = opt(fn)
    return fn


_realtime_option = click.option(
    "--realtime", is_flag=True,
    help="Platform: publish each block at its sample-clock time instead of as fast as the consumers take "
         "it. Meter and estimator follow their input and accept the flag without effect.")


@click.command("platform")
@_transport_options
@_realtime_option
def platform_command(bench, connect, listen, zenoh_config, config_path, realtime) -> None:
    """Run the platform node: excitation, Stewart platform, accelerometers -> platform/casing, /accelerometers."""
    from bench.nodes.platform_node import serve

    raise SystemExit(serve(bench, list(connect), list(listen), zenoh_config, config_path, realtime))


@click.command("meter")
@_transport_options
@_realtime_option
def meter_command(bench, connect, listen, zenoh_config, config_path, realtime) -> None:
    """Run the meter node: platform/casing -> meter/sensors, /casing_accelerometers, /drive, /phase."""
    from bench.nodes.meter_node import serve

    raise SystemExit(serve(bench, list(connect), list(listen), zenoh_config, config_path))


@click.command("estimator")
@_transport_options
@_realtime_option
def estimator_command(bench, connect, listen, zenoh_config, config_path, realtime) -> None:
    """Run the estimator node: accelerometers + meter streams -> Welch spectra, Delta-phi statistics."""
    from bench.nodes.estimator_node import serve

    raise SystemExit(serve(bench, list(connect), list(listen), zenoh_config, config_path))


@click.command("up")
@click.option("--bench", "bench", default="default", show_default=True, help="Bench name.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Bench TOML config overriding the defaults.")
@click.option("--realtime", is_flag=True, help="Pace the platform at the sample clock.")
@click.option("--rerun", "rerun_live", is_flag=True,
              help="Also show casing, sensors, Delta-phi and partial PSDs in a live Rerun viewer (loopback).")
@click.option("--log-dir", "log_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write each process's output to DIR/<node>.log (default: this terminal).")
def up_command(bench, config_path, realtime, rerun_live, log_dir) -> None:
    """Start the rendezvous router and the three nodes; stay until Ctrl-C, `bench down` or a node exits."""
    from contextlib import ExitStack

    from bench.config import build, load_config
    from bench.lab.node_executor import node_argv
    from bench.nodes.common import StreamRates
    from bench.transport.launcher import LaunchError, launch
    from bench.transport.session import TransportParams

    cfg = load_config(config_path)
    params = build(TransportParams, cfg["transport"], "transport")
    StreamRates.from_config(cfg)
    path = None if config_path is None else Path(config_path).resolve()
    try:
        bench_procs = launch({n: node_argv(n, bench, path, realtime) for n in NODE_NAMES}, bench, params=params,
                             config_path=path, log_dir=log_dir)
    except LaunchError as exc:
        raise click.ClickException(str(exc)) from None
    with bench_procs, ExitStack() as stack:
        click.echo(f"bench {bench!r} up: router on {bench_procs.rendezvous}; nodes "
                   + ", ".join(f"{p.name} (pid {p.proc.pid})" for p in bench_procs.processes))
        if rerun_live:
            from bench.nodes.rerun_bridge import RerunBridge

            try:
                stack.enter_context(RerunBridge(bench_procs.session, bench, cfg))
            except RuntimeError as exc:  # no viewer possible (no display, nothing to connect to)
                click.echo(f"bench up: {exc}; running without Rerun", err=True)
        click.echo(f"stop with Ctrl-C or `bench down --bench {bench}`")
        try:
            exited = bench_procs.wait()
        except KeyboardInterrupt:
            click.echo("stopping")
            return
    bad = [p for p in exited if p.proc.returncode != 0]
    if bad:
        raise click.ClickException(bad[0].describe_exit())
    click.echo(f"bench {bench!r} down")


@click.command("down")
@click.option("--bench", "bench", default="default", show_default=True, help="Bench name.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Bench TOML config (its [transport] finds the router).")
@click.option("--connect", "connect", multiple=True, metavar="ENDPOINT", help="Router endpoint to connect to.")
def down_command(bench, config_path, connect) -> None:
    """Stop a running bench: cmd/shutdown to every node, the router last."""
    from bench.config import transport_params
    from bench.transport.launcher import down
    from bench.transport.node import CommandError

    try:
        stopped = down(bench, params=transport_params(config_path), connect=list(connect) or None)
    except CommandError as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"bench {bench!r}: " + (f"stopped {', '.join(sorted(stopped))}" if stopped else "nothing running"))


@click.command("tap")
@click.argument("key")
@click.option("--duration", "duration_s", type=float, default=None, help="Stop after S seconds (default: Ctrl-C).")
@click.option("--max-blocks", "max_blocks", type=int, default=None, help="Stop after this many blocks.")
@click.option("--connect", "connect", multiple=True, metavar="ENDPOINT",
              help="Endpoint to connect to (default: the rendezvous router of the bench named in KEY).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Bench TOML config (its [transport] finds the router).")
def tap_command(key, duration_s, max_blocks, connect, config_path) -> None:
    """Watch the stream(s) KEY, e.g. cmfm/default/meter/sensors or 'cmfm/default/**'."""
    from bench.cli.tap import tap
    from bench.config import transport_params

    if duration_s is not None and duration_s <= 0:
        raise click.BadParameter(f"must be > 0 s, got {duration_s}", param_hint="--duration")
    tap(key, list(connect) or None, duration_s, max_blocks, click.echo, params=transport_params(config_path))


@click.group("nodes")
def node_group() -> None:
    """The bench's node processes (``python -m bench.nodes``)."""


for _cmd in (platform_command, meter_command, estimator_command):
    node_group.add_command(_cmd)
