"""The click options that several bench commands share, each defined (type, check, name) once.

Used by the ``bench`` CLI (:mod:`bench.cli`) and by the node processes (:mod:`bench.nodes.entry`), so it
lives below both. Every check fails as a click usage error: one line ``bench: error: Invalid value for
'--config': ...`` and exit status 2 (see :mod:`bench.errors`). Options that one command alone has stay
with that command.

Importing this module must not import zenoh or rerun: the node commands are listed (and say what to
install) without them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from bench.config import ConfigError, load_config
from bench.runs.models import MODEL_NAMES

F = TypeVar("F", bound=Callable[..., Any])

Decorator = Callable[[F], F]


def _check_config(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    """``--config``: besides existing and being readable (the type's check), valid TOML with known keys."""
    if value is None:
        return None
    try:
        load_config(value)
    except (ConfigError, UnicodeDecodeError, OSError) as exc:
        raise click.BadParameter(str(exc), ctx, param) from None
    return value


def _check_zenoh_config(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    """``--zenoh-config``: a JSON5 file zenoh accepts (checked only when zenoh is importable: without it
    the command says what to install)."""
    if value is None:
        return None
    try:
        import zenoh
    except ImportError:
        return value
    try:
        zenoh.Config.from_file(str(value))
    except Exception as exc:  # zenoh raises its own ZError for any unreadable or invalid file
        raise click.BadParameter(f"{str(value)!r} is not a valid Zenoh config: {exc}", ctx, param) from None
    return value


config_option: Decorator = click.option(
    "--config", "config_path", default=None, callback=_check_config,
    type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path),
    help="TOML file overriding any subset of the default config (see `bench config show`).",
)

bench_option: Decorator = click.option(
    "--bench", "bench", default="default", show_default=True, metavar="NAME",
    help="Bench name: the first key chunk after cmfm/ (benches with other names never meet).",
)

connect_option: Decorator = click.option(
    "--connect", "connect", multiple=True, metavar="ENDPOINT",
    help="Zenoh endpoint to connect to (repeatable; default: the bench's rendezvous router).",
)

listen_option: Decorator = click.option(
    "--listen", "listen", multiple=True, metavar="ENDPOINT",
    help="Zenoh endpoint to listen on (repeatable; default: none, a client of the router).",
)

zenoh_config_option: Decorator = click.option(
    "--zenoh-config", "zenoh_config", default=None, callback=_check_zenoh_config,
    type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path),
    help="Zenoh JSON5 config file used instead of the safe loopback defaults.",
)


def transport_options(fn: F) -> F:
    """``--connect``, ``--listen`` and ``--zenoh-config``: where a process meets the bench."""
    return connect_option(listen_option(zenoh_config_option(fn)))


model_option: Decorator = click.option(
    "--model", "model_name", type=click.Choice(MODEL_NAMES), default=None,
    help="Meter model (default: the config's [model] name).",
)

map_option: Decorator = click.option(
    "--map", "map_path", type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path), default=None,
    help="Channel map (TOML, docs/site.md) of the recordings: directions, sensitivities, positions.",
)

json_option: Decorator = click.option("--json", "as_json", is_flag=True, help="Print JSON instead of text.")


def realtime_option(help: str) -> Decorator:  # noqa: A002 - click's own keyword
    """``--realtime``: pace the platform at its sample clock (only the platform has a clock to pace)."""
    return click.option("--realtime", is_flag=True, help=help)


def rerun_option(help: str) -> Decorator:  # noqa: A002
    """``--rerun``: also stream to a live Rerun viewer (loopback)."""
    return click.option("--rerun", "rerun_live", is_flag=True, help=help)


def out_option(help: str, *, default: Path | None = None) -> Decorator:  # noqa: A002
    """``--out DIR``: the output folder (required unless a default is given)."""
    return click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=default,
                        required=default is None, show_default=default is not None, help=help)


def duration_option(help: str) -> Decorator:  # noqa: A002
    """``--duration S``: a time span [s], > 0 (default: the command's own)."""
    return click.option("--duration", "duration_s", type=click.FloatRange(min=0.0, min_open=True), default=None,
                        callback=_check_finite, metavar="S", help=help)


def _check_finite(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):  # FloatRange lets nan and inf through
        raise click.BadParameter(f"{value} is not a finite number", ctx, param)
    return value
