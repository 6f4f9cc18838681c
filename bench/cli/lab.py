"""Lab commands of the ``bench`` CLI: the campaign (``reproduce``) and one of its runs (``run``)."""

from __future__ import annotations

from pathlib import Path

import click

from bench.config import load_config
from bench.errors import require
from bench.options import config_option, duration_option, out_option, rerun_option


def register(cli: click.Group) -> None:
    """Add the lab commands to the ``bench`` group."""
    cli.add_command(reproduce_command)
    cli.add_command(run_command)


attach_option = click.option(
    "--bench", "bench", default=None, metavar="NAME",
    help="Run on the bench NAME already started with `bench up` (wherever its nodes run) instead of starting "
         "one.")


@click.command("reproduce")
@out_option("Folder for tables, figures, report, config and run.rrd.", default=Path("out"))
@config_option
@duration_option("Length of each run [s] (default: the config's experiments.duration_s, 60 s).")
@click.option("--block-size", "block_size", type=click.IntRange(min=1), default=None,
              help="Samples per block through the chain.")
@rerun_option("Also stream to a live Rerun viewer (loopback only).")
@click.option("--in-process", "in_process", is_flag=True,
              help="Run the nodes' code in this process on an in-memory bus instead of as Zenoh processes.")
@attach_option
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.pass_context
def reproduce_command(ctx: click.Context, out_dir: Path, config_path: Path | None, duration_s: float | None,
                      block_size: int | None, rerun_live: bool, in_process: bool, bench: str | None,
                      quiet: bool) -> None:
    """Run the campaign of Section 4 and write Tables 1-2, figures and report.md to OUT.

    By default the platform, meter and estimator run as separate node processes talking over Zenoh on
    localhost (a router process is started for the bench); --in-process gives the same tables in one
    process. A run that fails (a node lost, a stream incomplete) writes no tables and exits with status 1.
    """
    require("rerun", ctx.command_path)  # the campaign always writes run.rrd
    if in_process and bench is not None:
        raise click.UsageError("--in-process and --bench exclude each other")
    if not in_process:
        require("zenoh", f"{ctx.command_path} (without --in-process)")
    cfg = load_config(config_path)
    from bench.lab.reproduce import reproduce

    outcome = reproduce(cfg, out_dir, duration_s, block_size, progress=not quiet, in_process=in_process,
                        rerun_live=rerun_live, bench=bench, launch=bench is None)
    click.echo(f"wrote {len(outcome.files) + 3} files to {out_dir}/ "
               f"({outcome.simulated_s:g} s simulated in {outcome.wall_s:.1f} s)")
    for m in outcome.table1["modes"]:
        exp = m["experiment_hz"]
        click.echo(f"  mode {m['mode']}: model {m['model_hz']:.1f} Hz, identified "
                   f"{'-' if exp is None else f'{exp:.2f}'} Hz")
    for e in outcome.table2["experiments"]:
        click.echo(f"  experiment {e['experiment']}: measured {e['measured_norm']:.3f}, model {e['model_norm']:.3f}"
                   f" (paper {e['paper_measured_norm']}, {e['paper_model_norm']})")


@click.command("run")
@click.option("--experiment", "experiment", required=True, metavar="RUN",
              help="A run of the campaign by name: single_y, single_theta_x, single_theta_z, broadband, "
                   "table2_1 ... table2_5 (the names follow [experiments]).")
@config_option
@duration_option("Length of the run [s] (default: the config's experiments.duration_s).")
@attach_option
@click.option("--in-process", "in_process", is_flag=True, help="Run the nodes' code in this process.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.pass_context
def run_command(ctx: click.Context, experiment: str, config_path: Path | None, duration_s: float | None,
                bench: str | None, in_process: bool, as_json: bool) -> None:
    """Run one run of the campaign and print what the estimator measured (no tables, no files).

    With --bench it runs on a bench started with `bench up`; otherwise it starts its own (or, with
    --in-process, none). A run that fails exits with status 1.
    """
    import json

    from bench.lab.reproduce import open_executor
    from bench.runs.setup import campaign_runs, lab_setup

    if in_process and bench is not None:
        raise click.UsageError("--in-process and --bench exclude each other")
    if not in_process:
        require("zenoh", f"{ctx.command_path} (without --in-process)")
    cfg = load_config(config_path)
    setup = lab_setup(cfg, duration_s)
    runs = {r.name: r for r in campaign_runs(setup)}
    if experiment not in runs:
        raise click.BadParameter(f"no run {experiment!r} in the campaign (runs: {', '.join(runs)})",
                                 param_hint="--experiment")
    with open_executor(cfg, in_process, bench=bench, launch=bench is None) as executor:
        result = executor(setup, runs[experiment])
    est = result.estimate
    summary = {"run": experiment, "samples": result.n_samples, "duration_s": result.duration_s,
               "welch_averages": est.spectrum.n_averages, "delta_phi_rms_rad": est.delta_phi_rms_rad,
               "delta_phi_mean_rad": est.delta_phi_mean_rad, "drive_frequency_hz": est.drive_frequency_hz,
               "drive_amplitude_m": est.drive_amplitude_m}
    if result.control is not None:  # what the controller measured: worst direction's errors
        acc = result.control["accuracy"]
        summary["control_rms_error_db"] = max(v["rms_error_db"] for v in acc["directions"].values())
        summary["control_worst_band_db"] = max((v["worst_band_db"] for v in acc["directions"].values()), key=abs)
        summary["control_iterations"] = acc["iterations"]
        summary["control_pretest_s"] = acc["pretest_s"]
    if as_json:
        click.echo(json.dumps({k: (None if isinstance(v, float) and v != v else v) for k, v in summary.items()}))
    else:
        for k, v in summary.items():
            click.echo(f"{k}: {v:.6g}" if isinstance(v, float) else f"{k}: {v}")
