"""The command line of one node process: ``controller``, ``platform``, ``meter``, ``estimator``.

The same click commands are ``python -m bench.nodes NAME ...`` (how the executor and ``bench up`` start
the nodes, see :func:`bench.lab.node_executor.node_argv`) and ``bench NAME ...`` (registered by
:mod:`bench.cli.nodes`), so their options are defined once, here and in :mod:`bench.options`.

Importing this module does not import zenoh: each command checks for it when run and otherwise says
what to install (exit status 2, :mod:`bench.errors`).
"""

from __future__ import annotations

from pathlib import Path

import click

from bench.nodes.graph import node_help

from bench.errors import ContractGroup, needs
from bench.options import bench_option, config_option, realtime_option, transport_options


def _str(path: Path | None) -> str | None:
    return None if path is None else str(path)


@click.command("controller", help=node_help("controller"))
@bench_option
@transport_options
@config_option
@click.pass_context
@needs("zenoh")
def controller_command(ctx: click.Context, bench: str, connect: tuple[str, ...], listen: tuple[str, ...],
                       zenoh_config: Path | None, config_path: Path | None) -> None:
    from bench.nodes.controller_node import serve

    ctx.exit(serve(bench, list(connect), list(listen), _str(zenoh_config), _str(config_path)))


@click.command("platform", help=node_help("platform"))
@bench_option
@transport_options
@config_option
@realtime_option("Publish each block at its sample-clock time instead of as fast as the consumers take it.")
@click.pass_context
@needs("zenoh")
def platform_command(ctx: click.Context, bench: str, connect: tuple[str, ...], listen: tuple[str, ...],
                     zenoh_config: Path | None, config_path: Path | None, realtime: bool) -> None:
    from bench.nodes.platform_node import serve

    ctx.exit(serve(bench, list(connect), list(listen), _str(zenoh_config), _str(config_path), realtime))


@click.command("meter", help=node_help("meter"))
@bench_option
@transport_options
@config_option
@click.pass_context
@needs("zenoh")
def meter_command(ctx: click.Context, bench: str, connect: tuple[str, ...], listen: tuple[str, ...],
                  zenoh_config: Path | None, config_path: Path | None) -> None:
    from bench.nodes.meter_node import serve

    ctx.exit(serve(bench, list(connect), list(listen), _str(zenoh_config), _str(config_path)))


@click.command("estimator", help=node_help("estimator"))
@bench_option
@transport_options
@config_option
@click.pass_context
@needs("zenoh")
def estimator_command(ctx: click.Context, bench: str, connect: tuple[str, ...], listen: tuple[str, ...],
                      zenoh_config: Path | None, config_path: Path | None) -> None:
    from bench.nodes.estimator_node import serve

    ctx.exit(serve(bench, list(connect), list(listen), _str(zenoh_config), _str(config_path)))


NODE_COMMANDS: tuple[click.Command, ...] = (controller_command, platform_command, meter_command, estimator_command)
"""The node commands (the launcher, not this order, decides the start order)."""


@click.group("nodes", cls=ContractGroup)
def node_group() -> None:
    """The bench's node processes (``python -m bench.nodes NAME``)."""


for _cmd in NODE_COMMANDS:
    node_group.add_command(_cmd)
