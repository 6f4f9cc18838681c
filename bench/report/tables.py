"""From run results to Table 1 and Table 2: modal identification and the Eq. 29 comparison.

Every number produced here comes from the estimator's periodic FRF, cross-spectra and Delta-phi
statistics of the simulated signals; the nominal model enters only where the paper uses it (Eq. 29's
transmissibility, and to name which identified mode is which: by type and order, no search bands). The paper's own numbers are carried alongside for
comparison, never used to compute.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bench.runs.setup import LabSetup, RunResult
from bench.config import build
from bench.report.modal_id import ModalIdentification, identify_modes
from estimator.mode_matching import MatchingParams
from estimator.polymax import PolymaxParams
from bench.runs.broadband import FRF_OUTPUTS
from estimator.rms_error import PhaseErrorParams, rms_from_lines, rms_phase_error
from estimator.transmissibility import FrequencyGridParams
from estimator.welch import CrossSpectrum
from meter import paper_data
from meter.modal import CASING_AXES


def _participation_main(participation: np.ndarray | None) -> str | None:
    """The largest entry of a normalised participation matrix, as ``output/input``."""
    if participation is None:
        return None
    o, i = np.unravel_index(int(np.argmax(participation)), participation.shape)
    return f"{FRF_OUTPUTS[o]}/{CASING_AXES[i]}"


def _relative_level(sigma: np.ndarray, h: np.ndarray, u_rms: np.ndarray) -> dict[str, float | None]:
    """Per output, the median over lines of the output's uncertainty relative to its level in the run,
    ``sqrt(sum_i (sigma[o, i] u_i)^2 / sum_i |H[o, i] u_i|^2)`` [-] (None when not estimable)."""
    u = np.asarray(u_rms)[None, :, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.sqrt(np.sum((sigma * u) ** 2, axis=1) / np.sum(np.abs(h * u) ** 2, axis=1))
    return {o: _num(float(np.nanmedian(v))) if np.any(np.isfinite(v)) else None
            for o, v in zip(FRF_OUTPUTS, r, strict=True)}


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def broadband_identification(setup: LabSetup, broadband: RunResult) -> ModalIdentification:
    """pLSCF + LSFD + matching on the broadband run's periodic FRF (:mod:`bench.report.modal_id`)."""
    frf = broadband.estimate.frf
    if frf is None:
        raise ValueError(f"run {broadband.spec.name} has no periodic FRF (Table 1 needs the broadband run)")
    est = setup.cfg["estimator"]
    return identify_modes(frf, setup.nominal, setup.experiments.broadband.analysis_band_hz,
                          build(PolymaxParams, est["polymax"], "estimator.polymax"),
                          build(MatchingParams, est["matching"], "estimator.matching"))


def table1(setup: LabSetup, broadband: RunResult, ident: ModalIdentification | None = None) -> dict[str, Any]:
    """Table 1: natural frequencies and damping ratios identified from the broadband run's FRF.

    Per mode: frequency and damping ratio with their 1-sigma uncertainties, the measured participation
    (normalised ``|R[o, i]| u_rms[i]``, the largest pair and the full matrix), or why the mode was not
    identified. The as-built truth stands beside the measurement (``as_built_*``), never in it.
    """
    ident = broadband_identification(setup, broadband) if ident is None else ident
    frf = broadband.estimate.frf
    rows = []
    for k, m in enumerate(ident.modes):
        rows.append({
            "mode": k + 1,
            "description": paper_data.TABLE1_DESCRIPTIONS[k] if k < len(paper_data.TABLE1_DESCRIPTIONS) else "",
            "type": m.mode_type,
            "paper_model_hz": float(paper_data.TABLE1_MODEL_HZ[k]),
            "paper_experiment_hz": float(paper_data.TABLE1_EXPERIMENT_HZ[k]),
            "model_hz": float(setup.nominal.frequencies_hz[k]),
            "identified": bool(m.identified),
            "experiment_hz": _num(m.frequency_hz),
            "experiment_std_hz": _num(m.frequency_std_hz),
            "experiment_damping_ratio": _num(m.damping_ratio),
            "experiment_damping_std": _num(m.damping_std),
            "participation": _participation_main(m.participation),
            "participation_matrix": None if m.participation is None else np.round(m.participation, 4).tolist(),
            "reason": m.reason or None,
            "as_built_hz": float(setup.as_built.frequencies_hz[k]),
            "as_built_damping_ratio": float(setup.as_built.damping_ratios[k]),
        })
    return {
        "model": setup.nominal.name, "source_run": broadband.spec.name,
        "method": "pLSCF (PolyMAX) with stabilisation and automatic pole selection, LSFD residues, "
                  "classification by measured participation, matching by type and order",
        "frf": {"n_lines": int(frf.f_hz.size), "f_min_hz": float(frf.f_hz[0]), "f_max_hz": float(frf.f_hz[-1]),
                "realisations": frf.n_realisations, "periods_per_realisation": frf.n_periods,
                "max_condition": float(np.max(frf.condition)), "run_length_s": broadband.duration_s,
                "inputs": list(CASING_AXES), "outputs": list(FRF_OUTPUTS),
                "participation_order": "matrix rows = outputs, columns = inputs",
                # The noise level from the period scatter, the nonlinear-distortion level from the
                # realisation scatter, each relative to the output's level (median over lines).
                "relative_noise": _relative_level(frf.sigma_noise, frf.H, frf.u_rms),
                "relative_nonlinear": _relative_level(frf.sigma_nonlinear, frf.H, frf.u_rms)},
        "analysis_band_hz": list(ident.polymax.band_hz),
        "poles_hz": [float(p.frequency_hz) for p in ident.polymax.poles],
        "modes": rows,
    }


def psd_matrix_for_eq29(cs: CrossSpectrum, f_range_hz: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The measured 6x6 casing-acceleration cross-spectrum in Eq. 29's convention, phi[i, j] = E[A_i conj A_j].

    The estimator's G[i, j] = E[conj(X_i) X_j] is its transpose. Frequencies are cut to ``f_range_hz``
    (outside it the accelerometers see only their noise).
    """
    idx = [cs.index(a) for a in CASING_AXES]
    keep = (cs.f_hz >= f_range_hz[0]) & (cs.f_hz <= f_range_hz[1])
    g = cs.g[np.ix_(idx, idx)][:, :, keep]
    return cs.f_hz[keep], np.transpose(g, (1, 0, 2))


TABLE2_COLUMNS = ("experiment", "a_z_rms_m_s2", "measured_rms_rad", "measured_rms_u", "model_rms_rad",
                  "model_with_floor_rad",
                  "model_lines_rms_rad", "lines_vs_welch", "measured_norm", "model_norm", "paper_measured_norm",
                  "paper_model_norm")
"""Table 2's columns as written to CSV/Markdown (the JSON has every key)."""


def _eq29_params(setup: LabSetup, drive_amplitude_m: float) -> tuple[PhaseErrorParams, FrequencyGridParams]:
    base = build(PhaseErrorParams, setup.cfg["analysis"]["phase_error"], "analysis.phase_error")
    grid = build(FrequencyGridParams, setup.cfg["analysis"]["transmissibility"], "analysis.transmissibility")
    return PhaseErrorParams(drive_amplitude_m, setup.fs_hz, base.sidebands, base.grid), grid


def table2_row(setup: LabSetup, run: RunResult) -> dict[str, Any]:
    """One experiment's row: measured RMS Delta-phi, Eq. 29 on the Welch spectra and, for a multi-sine,
    Eq. 29's line form on the measured line amplitudes (``lines_vs_welch`` = line form / Welch form)."""
    est = run.estimate
    params, grid = _eq29_params(setup, est.drive_amplitude_m)
    f, phi = psd_matrix_for_eq29(est.spectrum, (grid.f_min_hz, grid.f_max_hz))
    # F(nu) of Eq. 28 is centred on the model's own omega_3, as in the paper: the model predicts the
    # error of a meter that is the model. (Centring it on the measured drive frequency instead
    # evaluates the nominal T_ycor 1.3 Hz above its own mode 3, ~3.5 % low for this hardware.)
    model = rms_phase_error(setup.nominal, f, phi, params, setup.lowpass,
                            sensitivity_rad_s_per_kg=setup.sensitivity_rad_s_per_kg)
    lines = None
    if est.lines is not None:
        keep = (est.lines.f_hz >= grid.f_min_hz) & (est.lines.f_hz <= grid.f_max_hz)
        ls = est.lines
        lines = rms_from_lines(setup.nominal, ls.f_hz[keep], ls.cross_power()[:, :, keep], params, setup.lowpass,
                               sensitivity_rad_s_per_kg=setup.sensitivity_rad_s_per_kg)
    a_z = est.spectrum.psd("a_z")
    band = (est.spectrum.f_hz >= grid.f_min_hz) & (est.spectrum.f_hz <= grid.f_max_hz)
    a_z_rms = float(np.sqrt(np.trapezoid(a_z[band], est.spectrum.f_hz[band])))
    return {
        "experiment": run.spec.experiment,
        "run": run.spec.name,
        "run_length_s": run.duration_s,
        "a_z_rms_m_s2": a_z_rms,
        "a_z_rms_target_m_s2": None if run.spec.casing_rms is None else float(run.spec.casing_rms[2]),
        "measured_rms_rad": est.delta_phi_rms_rad,
        # The measured RMS's normalised random error, from the scatter of its whole periods (NaN: < 2).
        "measured_rms_u": _num(est.delta_phi_rms_u),
        "model_rms_rad": model.sigma_rad,
        "model_lines_rms_rad": None if lines is None else lines.sigma_rad,
        "lines_vs_welch": None if lines is None else lines.sigma_rad / model.sigma_rad,
        "line_periods": None if est.lines is None else est.lines.n_periods,
        "measured_flow_rms_kg_s": est.delta_phi_rms_rad / abs(setup.sensitivity_rad_s_per_kg),
        "model_flow_rms_kg_s": model.flow_error_kg_s,
        "drive_frequency_hz": est.drive_frequency_hz,
        "drive_amplitude_m": est.drive_amplitude_m,
    }


def table2(setup: LabSetup, runs: Sequence[RunResult], floor: RunResult | None = None) -> dict[str, Any]:
    """Table 2: measured RMS Delta-phi against the Eq. 29 estimate from the measured accelerations.

    Eq. 29 uses the nominal model's transmissibility and drive frequency, the instrument's measured drive
    amplitude |y_act|, the demodulator's low-pass filter, and the measured 6x6 acceleration cross-spectrum
    (and, in multi-sine runs, the line form on the measured line amplitudes beside it). ``floor``, the
    noise-floor run (drive on, platform quiet), gives a row of its own (experiment ``"floor"``) and the
    column ``model_with_floor_rad`` = sqrt(model^2 + floor^2) of every row, the floor being measured.
    """
    rows = [table2_row(setup, run) for run in runs]
    floor_rad = None
    if floor is not None:
        floor_rad = floor.estimate.delta_phi_rms_rad
        rows.append({**table2_row(setup, floor), "experiment": "floor"})
    ref = rows[0]["measured_rms_rad"] if runs else float("nan")
    paper = {int(e): (float(m), float(p)) for e, m, p in zip(
        paper_data.TABLE2_EXPERIMENT, paper_data.TABLE2_MEASURED_NORM, paper_data.TABLE2_MODEL_NORM, strict=True)}
    for r in rows:
        r["model_with_floor_rad"] = None if floor_rad is None else float(np.hypot(r["model_rms_rad"], floor_rad))
        r["measured_norm"] = r["measured_rms_rad"] / ref
        r["model_norm"] = r["model_rms_rad"] / ref
        r["model_with_floor_norm"] = None if floor_rad is None else r["model_with_floor_rad"] / ref
        r["paper_measured_norm"], r["paper_model_norm"] = paper.get(r["experiment"], (None, None))
    grid = setup.table2_grid
    design = None if grid is None else {
        "period_s": grid.period_s, "line_spacing_hz": grid.spacing_hz, "f_min_hz": grid.f_min_hz,
        "f_max_hz": grid.f_max_hz, "n_lines": int(grid.frequencies_hz().size),
        "narrowest_mode": grid.narrowest_mode, "narrowest_bandwidth_hz": grid.narrowest_bandwidth_hz,
        "lines_per_narrowest_bandwidth": grid.lines_per_bandwidth, "designed_from": setup.nominal.name}
    return {"model": setup.nominal.name, "normalised_by": "experiment 1 measured_rms_rad",
            "excitation": setup.experiments.table2.excitation, "line_grid": design,
            "discard_s": setup.drive_on_discard_samples / setup.fs_hz,
            "noise_floor_rad": floor_rad, "rms_uncertainty": setup.experiments.table2.rms_uncertainty,
            "min_measured_s": setup.table2_min_measured_s, "experiments": rows}


def campaign_tables(setup: LabSetup, results: Mapping[str, RunResult],
                    ident: ModalIdentification | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Table 1 (from the broadband run) and Table 2 (from the table2 runs, in order, and the noise floor)."""
    t2_runs = sorted((r for r in results.values() if r.spec.kind == "table2"), key=lambda r: r.spec.experiment)
    floor = next((r for r in results.values() if r.spec.kind == "noise_floor"), None)
    return table1(setup, results["broadband"], ident), table2(setup, t2_runs, floor)
