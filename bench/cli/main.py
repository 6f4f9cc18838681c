"""The ``bench`` command line: the root group and the model and config commands.

The exit contract (:mod:`bench.errors`): every failure ends in one line ``bench: error: ...`` on stderr,
never a traceback; exit status 2 for bad arguments, config or input files, 1 for a run that failed.
Shared options are defined once in :mod:`bench.options`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from bench.config import load_config, render
from bench.errors import ContractGroup
from bench.options import config_option, json_option, model_option, out_option
from bench.runs.models import nominal_model
from estimator.vibration_criteria import vc_names


@click.group(cls=ContractGroup)
def cli() -> None:
    """cmfm-bench: a virtual shaker-test bench for Coriolis mass-flow meters.

    Exit status: 0 done, 1 a run that failed, 2 bad arguments, config or input files.
    """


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
@json_option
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
@out_option("Folder for the PNG figures and their CSV data.")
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
@click.option("--psd", "psd_path", type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path),
              default=None, help="CSV of a 6-direction disturbance PSD, header f_hz,a_x,a_y,a_z,alpha_Rx,alpha_Ry,"
                                 "alpha_Rz (format: docs/psd-format.md in the cmfm-bench repository).")
@click.option("--vc", "vc_name", type=click.Choice(vc_names(), case_sensitive=False), default=None,
              metavar="NAME", help=f"A vibration criterion curve: {', '.join(vc_names())}.")
@json_option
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


def _register_commands() -> None:
    """Commands that live in their own modules: the lab campaign, the Zenoh nodes (listed even without
    zenoh installed: run, they say what to install)."""
    from bench.cli.compare import register as register_compare
    from bench.cli.lab import register as register_lab
    from bench.cli.nodes import register as register_nodes
    from bench.cli.site import register as register_site

    register_compare(cli)
    register_lab(cli)
    register_nodes(cli)
    register_site(cli)


_register_commands()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``bench``: run the CLI and return its exit status (:mod:`bench.errors`)."""
    return cli.main(args=argv, prog_name="bench", standalone_mode=False)


if __name__ == "__main__":
    sys.exit(main())
