"""``bench compare``: meter designs side by side at a site or on VC curves, and ``--optimise``."""

from __future__ import annotations

from pathlib import Path

import click

from bench.config import ConfigError, load_config
from bench.options import map_option, out_option
from estimator.vibration_criteria import vc_names


def register(cli: click.Group) -> None:
    """Add ``compare`` to the ``bench`` group."""
    cli.add_command(compare_command)


def _check_configs(ctx: click.Context, param: click.Parameter, value: tuple[Path, ...]) -> tuple[Path, ...]:
    """Each CONFIG: valid TOML with known keys and valid values (as ``--config``)."""
    for path in value:
        try:
            load_config(path)
        except (ConfigError, UnicodeDecodeError, OSError) as exc:
            raise click.BadParameter(str(exc), ctx, param) from None
    return value


@click.command("compare")
@click.argument("configs", nargs=-1, callback=_check_configs, metavar="CONFIG...",
                type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path))
@click.option("--site", "site_paths", multiple=True, metavar="RECORD",
              type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path),
              help="A site: a six-direction casing-acceleration PSD (CSV, docs/psd-format.md, or UFF 58), or with "
                   "--map a recording (TDMS, UFF 58, WAV/FLAC, CSV, NPZ) as bench site reads it; repeatable, and "
                   "with --vc: each is one disturbance of the comparison.")
@map_option
@click.option("--vc", "vc_name", type=click.Choice(vc_names(), case_sensitive=False), default=None,
              metavar="NAME", help=f"A vibration criterion curve: {', '.join(vc_names())}.")
@click.option("--optimise", "ranges", multiple=True, metavar="PARAM=LO:HI",
              help="Minimise the RMS flow error over this [fem] parameter in [LO, HI] (SI; repeatable), "
                   "e.g. geometry.height_m=0.012:0.02. Takes at most one CONFIG (the base design) and one "
                   "disturbance; constraints in [analysis.optimise].")
@out_option("Folder for compare.json (optimise.json), report.md and the PNG.", default=Path("compare"))
def compare_command(configs: tuple[Path, ...], site_paths: tuple[Path, ...], map_path: Path | None,
                    vc_name: str | None, ranges: tuple[str, ...], out_dir: Path) -> None:
    """Compare two or more meter designs (config files) on the same disturbances: modes, S, RMS phase and
    flow error (Eq. 29) with the 1-D reduction beside them, the low-pass's response time, overlaid
    |T_dphi,a0|. The flow error decides. With --optimise: minimise it over FEM parameters and check the
    optimum with a time-domain run of its virtual instrument.
    """
    from bench.report.compare import (
        compare_files,
        evaluate_design,
        load_design,
        site_disturbance,
        summary_lines,
        unique_labels,
        vc_disturbance,
        write_files,
    )

    vc_list = [] if vc_name is None else [vc_name]
    if not site_paths and not vc_list:
        raise click.UsageError("give at least one disturbance: --site RECORD or --vc NAME")
    if map_path is not None and not site_paths:
        raise click.UsageError("--map goes with recordings: --site RECORD")
    if ranges:
        if len(configs) > 1:
            raise click.UsageError("--optimise takes at most one CONFIG (the base design)")
        if len(site_paths) + len(vc_list) != 1:
            raise click.UsageError("--optimise takes exactly one disturbance (--site RECORD or --vc NAME)")
        from bench.lab.optimise import outcome_files, outcome_lines, parse_range, run_optimisation

        parsed = [parse_range(r) for r in ranges]
        base = configs[0] if configs else None
        cfg = load_config(base)
        dist = site_disturbance(site_paths[0], map_path, cfg) if site_paths else vc_disturbance(vc_list[0], cfg)
        outcome = run_optimisation(base, parsed, dist)
        files = outcome_files(outcome)
        for line in outcome_lines(outcome):
            click.echo(line)
    else:
        if len(configs) < 2:
            raise click.UsageError("give two or more CONFIG files to compare (or --optimise PARAM=LO:HI)")
        labels = unique_labels(configs)
        designs = [load_design(p, label=label) for p, label in zip(configs, labels, strict=True)]
        cfg0 = designs[0].cfg
        disturbances = ([site_disturbance(p, map_path, cfg0) for p in site_paths]
                        + [vc_disturbance(v, cfg0) for v in vc_list])
        results = [evaluate_design(d, disturbances) for d in designs]
        files = compare_files(results)
        for line in summary_lines(results):
            click.echo(line)
    for path in write_files(out_dir, files):
        click.echo(f"wrote {path}")
