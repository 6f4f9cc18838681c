"""Lab commands of the ``bench`` CLI: the campaign (``reproduce``)."""

from __future__ import annotations

from pathlib import Path

import click

from bench.config import load_config
from bench.errors import require
from bench.options import config_option, duration_option, out_option, rerun_option


def register(cli: click.Group) -> None:
    """Add the lab commands to the ``bench`` group."""
    cli.add_command(reproduce_command)


@click.command("reproduce")
@out_option("Folder for tables, figures, report, config and run.rrd.", default=Path("out"))
@config_option
@duration_option("Length of each run [s] (default: the config's experiments.duration_s, 60 s).")
@click.option("--block-size", "block_size", type=click.IntRange(min=1), default=None,
              help="Samples per block through the chain.")
@rerun_option("Also stream to a live Rerun viewer (loopback only).")
@click.option("--in-process", "in_process", is_flag=True,
              help="Run the nodes' code in this process on an in-memory bus instead of as Zenoh processes.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.pass_context
def reproduce_command(ctx: click.Context, out_dir: Path, config_path: Path | None, duration_s: float | None,
                      block_size: int | None, rerun_live: bool, in_process: bool, quiet: bool) -> None:
    """Run the campaign of Section 4 and write Tables 1-2, figures and report.md to OUT.

    By default the platform, meter and estimator run as separate node processes talking over Zenoh on
    localhost (a router process is started for the bench); --in-process gives the same tables in one
    process. A run that fails (a node lost, a stream incomplete) writes no tables and exits with status 1.
    """
    require("rerun", ctx.command_path)  # the campaign always writes run.rrd
    if not in_process:
        require("zenoh", f"{ctx.command_path} (without --in-process)")
    cfg = load_config(config_path)
    from bench.lab.reproduce import reproduce

    outcome = reproduce(cfg, out_dir, duration_s, block_size, progress=not quiet, in_process=in_process,
                        rerun_live=rerun_live)
    click.echo(f"wrote {len(outcome.files) + 3} files to {out_dir}/ "
               f"({outcome.simulated_s:g} s simulated in {outcome.wall_s:.1f} s)")
    for m in outcome.table1["modes"]:
        exp = m["experiment_hz"]
        click.echo(f"  mode {m['mode']}: model {m['model_hz']:.1f} Hz, identified "
                   f"{'-' if exp is None else f'{exp:.2f}'} Hz")
    for e in outcome.table2["experiments"]:
        click.echo(f"  experiment {e['experiment']}: measured {e['measured_norm']:.3f}, model {e['model_norm']:.3f}"
                   f" (paper {e['paper_measured_norm']}, {e['paper_model_norm']})")
