"""``bench reproduce``: run the campaign and write Tables 1-2, figures, the report and the effective config.

Outputs in the folder ``out``:

* ``table1.json|md|csv``, ``table2.json|md|csv``: the tables (numbers from the simulated signals);
* ``stabilisation_diagram.png|csv``: Table 1's pLSCF stabilisation diagram;
* ``broadband_frf.uff``: the broadband run's measured FRF matrix, UFF dataset 58 (pyuff);
* ``fig*.png`` + ``fig*.csv``: Fig. 5, 6 (model) and Fig. 8, 9, 10 (measured against model);
* ``report.md``: tables, figures and the readings chosen for what the paper leaves open;
* ``config.toml``: the configuration the runs used (``--duration`` and ``--block-size`` included), documented;
* ``run.rrd``: the Rerun recording (decimated signals and the spectra against model curves).
"""

from __future__ import annotations

import csv
import json
import time
from functools import partial
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.config import merge, render, rerun_params
from bench.lab.executor import InProcessExecutor
from bench.nodes.rerun_bridge import RerunBridge
from bench.report.lab_figures import fig8_transmissibility, fig9_psd_estimates, fig10_disturbance_psds
from bench.report.model_figures import write_model_figures
from bench.report.modal_figures import stabilisation_diagram
from bench.report.tables import TABLE2_COLUMNS, broadband_identification, campaign_tables
from bench.report.uff import write_frf_uff
from bench.runs.programs import run_plan
from bench.runs.setup import LabSetup, RunKind, RunResult, campaign_runs, lab_setup
from meter.modal import CASING_AXES


TABLE1_COLUMNS = ("mode", "description", "type", "paper_model_hz", "paper_experiment_hz", "model_hz",
                  "experiment_hz", "experiment_std_hz", "experiment_damping_ratio", "experiment_damping_std",
                  "participation", "reason", "as_built_hz", "as_built_damping_ratio")


@dataclass(frozen=True)
class CampaignOutcome:
    table1: dict[str, Any]
    table2: dict[str, Any]
    results: dict[str, RunResult]
    wall_s: float
    simulated_s: float
    files: list[Path]


def run_campaign(setup: LabSetup, executor: Callable[..., RunResult], progress: bool = False,
                 recorder=None) -> tuple[dict[str, RunResult], float]:
    """Run every campaign run of ``setup`` on ``executor``; the results by run name and the wall time [s].

    ``recorder`` (a :class:`~bench.recording.view.RerunRecorder`) gets each finished run's spectra.
    """
    t0 = time.perf_counter()
    runs = campaign_runs(setup)
    total = sum(int(round(run_plan(setup, r)[0].duration_s * setup.fs_hz)) for r in runs)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="sample", unit_scale=True, desc="campaign", dynamic_ncols=True)
    results: dict[str, RunResult] = {}
    t_offset = 0.0
    try:
        for spec in runs:
            if bar is not None:
                bar.set_postfix_str(spec.name)
            results[spec.name] = executor(setup, spec, bar.update if bar is not None else None)
            if recorder is not None:
                _record_run(recorder, setup, results[spec.name], t_offset_s=t_offset)
            t_offset += results[spec.name].duration_s
    finally:
        if bar is not None:
            bar.close()
    return results, time.perf_counter() - t0


def open_executor(cfg: Mapping[str, Any], in_process: bool, *, bench: str | None = None, launch: bool = True,
                  log_dir: str | Path | None = None, realtime: bool = False) -> AbstractContextManager:
    """The bench a campaign runs on: in this process, or the node processes (started here, or a bench
    already up with ``launch=False``)."""
    if in_process:
        return InProcessExecutor(cfg)
    from bench.lab.node_executor import NodeExecutor  # needs zenoh

    return NodeExecutor(cfg, bench, launch=launch, log_dir=log_dir, realtime=realtime)


def _record_run(recorder, setup: LabSetup, result: RunResult, t_offset_s: float) -> None:
    """Log a finished run's spectra to Rerun, against the model curves where the paper has them."""
    from bench.report.lab_figures import FIG8_PATHS
    from estimator import frf
    from estimator.transmissibility import transmissibility

    cs = result.estimate.spectrum
    t_end = t_offset_s + result.duration_s
    recorder.log_text(f"run {result.spec.name} done: {result.n_samples} samples", t_s=t_end)
    keep = (cs.f_hz >= 1.0) & (cs.f_hz <= 1000.0)
    f = cs.f_hz[keep]
    recorder.log_spectrum("psd/casing", f, np.stack([cs.psd(a)[keep] for a in CASING_AXES]), kind="psd",
                          channel_names=CASING_AXES, t_s=t_end)
    recorder.log_spectrum("psd/act_cor", f, np.stack([cs.psd("y_act")[keep], cs.psd("y_cor")[keep]]), kind="psd",
                          channel_names=("y_act", "y_cor"), t_s=t_end)
    t_model = transmissibility(setup.nominal, f)
    for run, x, y, row, col in FIG8_PATHS:
        if run == result.spec.name:
            recorder.log_spectrum(f"tf/{y}_{x}", f, frf.h1(cs, x, y)[keep], kind="tf_mag",
                                  model=(f, np.abs(t_model[row, col])), t_s=t_end)
            recorder.log_spectrum("coherence/dominant", f, frf.coherence(cs, x, y)[keep], kind="coherence",
                                  t_s=t_end)


def write_tables(out: Path, table1: dict[str, Any], table2: dict[str, Any]) -> list[Path]:
    """``table1.*`` and ``table2.*`` as JSON, Markdown and CSV."""
    files = []
    for name, table, rows_key, cols in (
        ("table1", table1, "modes", TABLE1_COLUMNS),
        ("table2", table2, "experiments", TABLE2_COLUMNS),
    ):
        (out / f"{name}.json").write_text(json.dumps(table, indent=1) + "\n")
        with (out / f"{name}.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in table[rows_key]:
                w.writerow([row.get(c) for c in cols])
        (out / f"{name}.md").write_text(markdown_table(table[rows_key], cols) + "\n")
        files += [out / f"{name}.json", out / f"{name}.csv", out / f"{name}.md"]
    return files


def _levels(levels: Mapping[str, float | None]) -> str:
    return ", ".join(f"{k} {_fmt(v)}" for k, v in levels.items())


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_table(rows: list[Mapping[str, Any]], cols: tuple[str, ...]) -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def reproduce(cfg: Mapping[str, Any], out_dir: Path, duration_s: float | None = None,
              block_size: int | None = None, progress: bool = True, *, in_process: bool = False,
              rerun_live: bool = False, bench: str | None = None, launch: bool = True,
              log_dir: str | Path | None = None, realtime: bool = False) -> CampaignOutcome:
    """The whole campaign: runs, tables, figures, report, config and Rerun recording into ``out_dir``.

    The config and the campaign are validated before any bench starts (a ConfigError names the bad value
    and leaves no process behind). The runs go through the node processes (``bench``: an existing bench
    with ``launch=False``) or, with ``in_process``, through the same node code in this process. One Rerun
    recording holds the streams (subscribed on the bench's bus) and each run's spectra. Raises
    ``RunIncomplete`` (no tables written) if a run fails.
    """
    setup = lab_setup(cfg, duration_s, block_size)
    campaign_runs(setup)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    how = "in process (the nodes' code on the in-memory bus)" if in_process else "through the Zenoh nodes"
    with open_executor(cfg, in_process, bench=bench, launch=launch, log_dir=log_dir, realtime=realtime) as ex:
        record = partial(ex.subscriber, complete=True)  # the campaign's own recording: every block
        with RerunBridge(record, ex.bench, ex.rates, rerun_params(cfg), rrd_path=out / "run.rrd",
                         live=rerun_live) as bridge:
            results, wall = run_campaign(setup, ex, progress, bridge.recorder)
    ident = broadband_identification(setup, results["broadband"])
    t1, t2 = campaign_tables(setup, results, ident)
    files = write_tables(out, t1, t2)
    files += stabilisation_diagram(ident, results["broadband"].estimate.frf, out)
    files.append(write_frf_uff(results["broadband"].estimate.frf, out / "broadband_frf.uff"))
    files += write_model_figures(cfg, out, setup.nominal.name)
    files += fig8_transmissibility(results, setup.nominal, out)
    files += fig9_psd_estimates(results["broadband"], setup.nominal, out)
    t2_runs = sorted((r for r in results.values() if r.spec.kind is RunKind.TABLE2), key=lambda r: r.spec.experiment)
    files += fig10_disturbance_psds(t2_runs, out)
    # The config the runs used: --duration and --block-size included, every key with its doc and unit.
    used = merge(cfg, {"experiments": {"duration_s": setup.duration_s, "block_size": setup.block_size}})
    (out / "config.toml").write_text(render(used))
    simulated = sum(r.duration_s for r in results.values())
    outcome = CampaignOutcome(t1, t2, results, wall, simulated, files)
    (out / "report.md").write_text(report_markdown(setup, outcome, how))
    return outcome


def _table2_design(t2: Mapping[str, Any]) -> list[str]:
    """The Table 2 test design in words: line grid, start-up discard, run lengths."""
    g = t2.get("line_grid")
    lengths = sorted({r["run_length_s"] for r in t2["experiments"]})
    out = [f"Excitation: **{t2['excitation']}**. Drive-on runs discard their first {t2['discard_s']:g} s: the "
           "drive's start-up (a chirp over the nominal model's search range and its ring-down, from which the "
           "resonance, |H| and the decay rate are measured) plus its settling time. Run lengths: "
           f"{', '.join(f'{v:g}' for v in lengths)} s."]
    if g is not None:
        out.append(
            f"Line grid (designed from the nominal model {g['designed_from']}): period {g['period_s']:g} s, "
            f"lines every {g['line_spacing_hz']:.4g} Hz from {g['f_min_hz']:g} to {g['f_max_hz']:g} Hz "
            f"({g['n_lines']} lines per direction); the narrowest nominal resonance (mode {g['narrowest_mode']}, "
            f"2 zeta f = {g['narrowest_bandwidth_hz']:.4g} Hz) holds {g['lines_per_narrowest_bandwidth']:.3g} "
            "line spacings. The measured part of each run is a whole number of periods (rounded up), at least "
            f"{t2['min_measured_s']:.4g} s: the record that measures a noise-limited RMS to "
            f"{100 * t2['rms_uncertainty']:g} % (one standard deviation, from the low-pass's statistical bandwidth).")
    return ["", *out]


def control_markdown(results: Mapping[str, RunResult], fs_hz: float) -> list[str]:
    """The report's section on the controlled runs: schedule and the accuracy the controller measured."""
    lines: list[str] = []
    for name, r in results.items():
        if r.control is None:
            continue
        acc, sch = r.control["accuracy"], r.control["schedule"]
        if not lines:
            lines += ["## Shaker control", "",
                      "The controlled runs' drive comes from the controller node, which sees only its drive and "
                      "the six leg accelerometers (casing accelerations by Eq. 30). Control error per direction "
                      "over the measured segment, from the accelerometers: RMS over the lines of "
                      "10 log10(measured / target) (line power of a multi-sine, Welch PSD of a random run), and "
                      "the worst 1/6-octave band.", ""]
        measured = (f"{acc['averages']} Welch averages" if acc.get("kind") == "random"
                    else f"{acc['measured_periods']} measured periods")
        lines += [f"Run `{name}`: pre-test {acc['pretest_s']:g} s, measurement from "
                  f"{sch['measurement'] / fs_hz:g} s of {sch['end'] / fs_hz:g} s, {acc['iterations']} corrections, "
                  f"{measured}, control band "
                  f"{acc['control_band_hz'][0]:g}-{acc['control_band_hz'][1]:g} Hz, within tolerance: "
                  f"{'yes' if acc['within_tolerance'] else 'no'}.", "",
                  "| direction | rms_error_db | worst_band_db | worst_band | tolerance_db |", "|---|---|---|---|---|"]
        lines += [f"| {d} | {v['rms_error_db']:.3g} | {v['worst_band_db']:+.3g} | {v['worst_band']} | "
                  f"{v['tolerance_db']:g} |" for d, v in acc["directions"].items()]
        lines.append("")
    return lines


def report_markdown(setup: LabSetup, outcome: CampaignOutcome, how: str) -> str:
    """The campaign report: what ran, the tables, the figures, the readings chosen."""
    t1, t2 = outcome.table1, outcome.table2
    crest = next((r.crest_factor for r in outcome.results.values() if r.crest_factor is not None), None)
    lines = [
        "# cmfm-bench campaign report",
        "",
        f"Nominal model: **{setup.nominal.name}**; virtual hardware: as built from the "
        f"**{setup.cfg['meter']['hardware_model']}** model with `[meter.as_built]`. Ran {how}: "
        f"{len(outcome.results)} runs of {setup.duration_s:g} s (the broadband run "
        f"{outcome.results['broadband'].duration_s:g} s, its schedule's length) at {setup.fs_hz:g} Hz "
        f"({outcome.simulated_s:g} s simulated) in {outcome.wall_s:.1f} s wall "
        f"({outcome.simulated_s / outcome.wall_s:.1f}x real time).",
        "",
        "Every measured number below comes from the simulated signals through the estimator; the paper's "
        "columns are shown for comparison only.",
        "",
        "## Table 1: natural frequencies",
        "",
        "`experiment_hz`, `experiment_damping_ratio` and their 1-sigma `*_std` are identified from the "
        "broadband run's leakage-free periodic FRF (orthogonal multi-sine, Pintelon and Schoukens) by pLSCF "
        "with a stabilisation diagram and automatic pole selection, LSFD residues, classification of each "
        "pole by its measured participation (`participation`: the largest output/input pair of "
        "|R| u_rms) and matching to the nominal modes by type and order. No search bands: a mode that "
        "is not resolved is reported with its `reason`. `as_built_*` is the virtual hardware's truth, beside "
        "the measurement for comparison.",
        "",
        markdown_table(t1["modes"], TABLE1_COLUMNS),
        "",
        f"Measured FRF: {t1['frf']['n_lines']} lines {t1['frf']['f_min_hz']:g}-{t1['frf']['f_max_hz']:g} Hz, "
        f"{t1['frf']['realisations']} realisations x {t1['frf']['periods_per_realisation']} periods "
        f"(broadband run {t1['frf']['run_length_s']:g} s), largest condition number of the realisation matrix "
        f"{t1['frf']['max_condition']:.3g}; median relative noise level (period scatter) "
        f"{_levels(t1['frf']['relative_noise'])}, nonlinear distortion level (realisation scatter) "
        f"{_levels(t1['frf']['relative_nonlinear'])}. The FRF matrix is in `broadband_frf.uff` (UFF 58: FRFs of y_act, y_cor, s1, s2 over "
        "the six casing accelerations). Stabilisation diagram:",
        "",
        "![Stabilisation diagram](stabilisation_diagram.png)",
        "Data: `stabilisation_diagram.csv`",
        "",
        *control_markdown(outcome.results, setup.fs_hz),
        "## Table 2: RMS phase error",
        "",
        "`measured_rms_rad` is the RMS of the instrument's Delta-phi, `measured_rms_u` its normalised random "
        "error (one standard deviation) from the scatter of its whole periods; `model_rms_rad` is Eq. 29 with the nominal "
        "model's transmissibility and drive frequency, the measured 6x6 casing-acceleration cross-spectrum (Welch), "
        "the measured drive amplitude, and the demodulator's low-pass; `model_lines_rms_rad` is Eq. 29's line "
        "form on the measured line amplitudes (whole periods, their 6x6 cross-powers), `lines_vs_welch` its "
        "ratio to the Welch form. The `floor` row is the noise-floor run (drive on, platform quiet); "
        "`model_with_floor_rad` = sqrt(model^2 + floor^2) with the measured floor. Normalised by experiment 1's "
        "measured value.",
        "",
        *_table2_design(t2),
        "",
        markdown_table(t2["experiments"], TABLE2_COLUMNS),
        "",
        "## Figures",
        "",
    ]
    for name, title in (("fig5_transmissibility", "Fig. 5: model transmissibilities"),
                        ("fig6_phase_transmissibility", "Fig. 6: phase-difference transmissibility"),
                        ("fig8_transmissibility_measured", "Fig. 8: measured against modelled transmissibility"),
                        ("fig9_psd_estimates", "Fig. 9: measured and estimated displacement PSDs"),
                        ("fig10_disturbance_psds", "Fig. 10: disturbance PSDs with VC curves"),
                        ("fig11b_origin_shift", "Fig. 11b: origin shift"),
                        ("fig3_mode_shapes", "Fig. 3: FEM mode shapes"),
                        ("fig4_mode_shapes_along_tube", "Fig. 4: mode shapes along the tube")):
        if any(p.name == f"{name}.png" for p in outcome.files):
            lines += [f"### {title}", "", f"![{title}]({name}.png)", f"Data: `{name}.csv`", ""]
    lp = setup.lowpass
    lines += [
        "## Readings chosen where the paper is silent",
        "",
        f"- Demodulator low-pass: {lp.kind}, order {lp.order}, cut-off {lp.cutoff_hz:g} Hz (the paper's "
        "'10 Hz band-pass' read as the total bandwidth, Eq. 28); see `[meter.lowpass]`.",
        f"- Drive amplitude |y_act| set-point {setup.drive.amplitude_m:g} m; sensor noise "
        f"{setup.sensors.noise_asd_m_per_rthz:g} m/sqrt(Hz), set so experiment 1 is noise-limited (model about "
        "0.2 of measured, as in the paper); every run draws its own sensor and accelerometer noise.",
        "- Fig. 10's per-direction spectra are unpublished: a_z follows Table 2, a_y (the direction that "
        "dominates Delta-phi) is proportional to Table 2's model column, see `[experiments.table2]`.",
        "- Eq. 11's flow unit read as g/h (`[model.paper] flow_unit_kg_s`).",
        f"- Multi-sine crest factor per direction (broadband run): "
        f"{', '.join(f'{c:.2f}' for c in crest) if crest is not None else 'n/a'}.",
        "",
        "The effective configuration is in `config.toml`; the Rerun recording in `run.rrd` "
        "(open it with `rerun run.rrd`).",
        "",
    ]
    return "\n".join(lines)
