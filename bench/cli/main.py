"""The ``bench`` command line.

Every error in arguments, files or config ends in one line ``bench: error: ...`` naming the bad value,
and exit status 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from bench.config import ConfigError, load_config, render
from bench.runs.models import MODEL_NAMES, nominal_model

EXIT_USAGE = 2
EXIT_RUN_FAILED = 1

config_option = click.option(
    "--config", "config_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="TOML file overriding any subset of the default config (see `bench config show`).",
)
model_option = click.option(
    "--model", "model_name", type=click.Choice(MODEL_NAMES), default=None,
    help="Meter model (default: the config's [model] name).",
)


@click.group()
def cli() -> None:
    """cmfm-bench: a virtual shaker-test bench for Coriolis mass-flow meters."""


# ----------------------------------------------------------------------------------- config
@cli.group()
def config() -> None:
    """Inspect the configuration."""


@config.command("show")
@config_option
def config_show(config_path: Path | None) -> None:
    """Print the effective config as TOML (defaults merged with --config), every key with its doc and unit."""
    click.echo(render(load_config(config_path)), nl=False)


# ----------------------------------------------------------------------------------- model
@cli.group()
def model() -> None:
    """Model-side results: modes, figures, RMS flow error (Sections 2-3, 5.1)."""


@model.command("modes")
@model_option
@config_option
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
def model_modes(model_name: str | None, config_path: Path | None, as_json: bool) -> None:
    """Natural frequencies and mode types of the meter model."""
    cfg = load_config(config_path)
    m = nominal_model(cfg, model_name)
    modes = [
        {"mode": i + 1, "frequency_hz": round(float(f), 4), "type": t}
        for i, (f, t) in enumerate(zip(m.frequencies_hz, m.mode_types, strict=True))
    ]
    if as_json:
        click.echo(json.dumps({"model": m.name, "modes": modes}))
        return
    click.echo(f"model: {m.name}")
    click.echo(f"{'mode':>4}  {'f [Hz]':>10}  type")
    for row in modes:
        click.echo(f"{row['mode']:>4}  {row['frequency_hz']:>10.2f}  {row['type']}")


@model.command("figures")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for the PNG figures and their CSV data.")
@model_option
@config_option
def model_figures(out_dir: Path, model_name: str | None, config_path: Path | None) -> None:
    """Figures in the manner of the paper's Fig. 3, 4, 5, 6 and 11b, with the CSV data behind each."""
    from bench.report.model_figures import write_model_figures

    cfg = load_config(config_path)
    for path in write_model_figures(cfg, out_dir, model_name):
        click.echo(str(path))


@model.command("error")
@model_option
@config_option
@click.option("--psd", "psd_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="CSV of a 6-direction disturbance PSD (see docs/psd-format.md).")
@click.option("--vc", "vc_name", default=None, help="A Vibration Criterion curve, e.g. VC-C.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of text.")
def model_error(model_name: str | None, config_path: Path | None, psd_path: Path | None,
                vc_name: str | None, as_json: bool) -> None:
    """RMS phase and mass-flow error (Eq. 29/33) for a disturbance PSD or a VC curve."""
    from bench.report.model_error import model_error_report

    if (psd_path is None) == (vc_name is None):
        raise click.UsageError("give exactly one of --psd FILE or --vc NAME")
    cfg = load_config(config_path)
    report = model_error_report(cfg, model_name, psd_path=psd_path, vc_name=vc_name)
    if as_json:
        click.echo(json.dumps(report))
    else:
        for key, value in report.items():
            click.echo(f"{key}: {value}")


def _register_optional_commands() -> None:
    """Commands that live in their own modules: the lab campaign, the Zenoh nodes."""
    from bench.cli.lab import register as register_lab

    register_lab(cli)
    try:
        from bench.cli.nodes import register as register_nodes
    except ImportError:  # the node commands are optional until their module exists
        return
    register_nodes(cli)


_register_optional_commands()


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI, turning every user error into one line and exit status 2."""
    try:
        cli.main(args=argv, prog_name="bench", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("bench: aborted", err=True)
        return 130
    except click.exceptions.UsageError as exc:
        click.echo(f"bench: error: {exc.format_message()}", err=True)
        return EXIT_USAGE
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        click.echo(f"bench: error: {exc}", err=True)
        return EXIT_USAGE
    except RuntimeError as exc:  # a run that could not complete (a node lost, a stream cut): no tables
        from bench.lab.node_executor import RunIncomplete

        if not isinstance(exc, RunIncomplete):
            raise
        click.echo(f"bench: error: {exc}", err=True)
        return EXIT_RUN_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
