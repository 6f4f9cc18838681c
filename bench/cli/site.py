"""``bench site``: is this place good enough for this meter?

``bench site (RECORD... --map MAP.toml | --psd FILE | --vc NAME) [--config FILE] [--out DIR]
[--limit-g-h X] [--response-time-s T] [--full-scale-g-h F] [--verify]``

Reads the recordings in chunks (:mod:`bench.readers`), assesses the site (:mod:`bench.report.site`),
optionally drives the virtual instrument with the record (:mod:`bench.report.site_verify`), prints a
summary and writes ``site.json``, ``report.md`` and PNGs to DIR (:mod:`bench.report.site_output`). All
checks run before anything is written.
"""

from __future__ import annotations

import math
from pathlib import Path

import click

from bench.config import build, load_config
from bench.errors import BadInput
from bench.options import config_option, map_option, model_option
from estimator.vibration_criteria import vc_names


def _positive(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"must be a positive number, got {value}", ctx, param)
    return value


@click.command("site")
@click.argument("records", nargs=-1, type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path))
@map_option
@click.option("--psd", "psd_path", type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path),
              default=None, help="A six-direction PSD file instead of recordings: CSV (docs/psd-format.md) or UFF 58 (function type 9).")
@click.option("--vc", "vc_name", type=click.Choice(vc_names(), case_sensitive=False), default=None,
              metavar="NAME", help=f"A vibration criterion curve instead of recordings: {', '.join(vc_names())}.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("site-out"),
              show_default=True, help="Folder for site.json, report.md and the PNG figures.")
@click.option("--limit-g-h", "limit_g_h", type=float, default=None, callback=_positive,
              help="Pass/fail limit on the RMS flow error [g/h].")
@click.option("--response-time-s", "response_time_s", type=float, default=None, callback=_positive,
              help="Longest acceptable 10-90 % step-response time [s]: names the best low-pass within it.")
@click.option("--full-scale-g-h", "full_scale_g_h", type=float, default=None, callback=_positive,
              help="The meter's full scale [g/h]: the RMS flow error also as a percentage of it.")
@click.option("--verify", is_flag=True, help="Drive the virtual instrument with the record and compare.")
@model_option
@config_option
def site(records: tuple[Path, ...], map_path: Path | None, psd_path: Path | None, vc_name: str | None,
         out_dir: Path, limit_g_h: float | None, response_time_s: float | None, full_scale_g_h: float | None,
         verify: bool, model_name: str | None, config_path: Path | None) -> None:
    """Assess a site from accelerometer recordings (TDMS, UFF 58, WAV/FLAC, CSV, NPZ), a PSD or a VC curve."""
    from bench.report.site import SiteContext, assess_site, measure_site, open_site_stream, psd_spectrum, read_site_psd
    from bench.report.site_output import summary_lines, write_site_outputs
    from estimator.vibration_criteria import VcSpectrumParams, vc_psd6

    given = sum([bool(records), psd_path is not None, vc_name is not None])
    if given != 1:
        raise click.UsageError("give recordings (RECORD... --map MAP.toml), or --psd FILE, or --vc NAME")
    if records and map_path is None:
        raise click.UsageError("recordings need a channel map: --map MAP.toml")
    if not records and map_path is not None:
        raise click.UsageError("--map goes with recordings")
    if verify and not records:
        raise click.UsageError("--verify drives the instrument with a recording: give RECORD... --map")
    cfg = load_config(config_path)
    ctx = SiteContext.from_config(cfg, model_name)
    if records:
        stream = open_site_stream(records, map_path, cfg)
        spec = measure_site(stream, ctx)
    elif psd_path is not None:
        spec = read_site_psd(psd_path)
    else:
        f, phi = vc_psd6(vc_name, build(VcSpectrumParams, cfg["analysis"]["vc"], "analysis.vc"))
        spec = psd_spectrum(f, phi, f"vc: {vc_name}")
    if spec.f_hz.size < 2:
        raise BadInput(f"{spec.source}: fewer than two frequencies in the analysed range")
    result = assess_site(spec, ctx, limit_g_h=limit_g_h, response_time_s=response_time_s,
                         full_scale_g_h=full_scale_g_h)
    if verify:
        from bench.report.site_verify import verify_site

        v = verify_site(stream, cfg)
        result["verify"] = {
            "delta_phi_rms_rad": v.delta_phi_rms_rad, "background_rms_rad": v.background_rms_rad,
            "corrected_rms_rad": v.corrected_rms_rad, "settled_samples": v.n_samples,
            "instrument_rate_hz": v.fs_hz, "resampling": f"{v.up}/{v.down}",
            "measured_over_predicted": v.corrected_rms_rad / result["rms_phase_error_rad"],
        }
    for line in summary_lines(result):
        click.echo(line)
    for path in write_site_outputs(result, out_dir):
        click.echo(f"wrote {path}")


def register(cli: click.Group) -> None:
    """Add ``bench site`` to the root group."""
    cli.add_command(site)
