"""From run results to Table 1 and Table 2: resonance identification and the Eq. 29 comparison.

Every number produced here comes from the estimator's cross-spectra and Delta-phi statistics of the
simulated signals; the nominal model enters only where the paper uses it (Eq. 29's transmissibility, and
to name which measured peak is which mode). The paper's own numbers are carried alongside for
comparison, never used to compute.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.runs.setup import LabSetup, RunResult
from bench.config import build
from estimator.identification import IdentificationParams, ModeEstimate, identify_from_spectrum
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from estimator.transmissibility import FrequencyGridParams
from estimator.welch import CrossSpectrum
from meter import paper_data
from meter.modal import CASING_AXES, ModalModel

#: Which measured transfer functions show which mode type (Section 3.3 and Fig. 9): the Coriolis modes in
#: y_cor from a_y and alpha_Rx, the actuation modes in y_act from alpha_Rz, the in-plane modes in y_act
#: (through the sensors' in-plane crosstalk) from the in-plane inputs a_x, a_z and alpha_Ry.
IDENTIFICATION_PATHS: dict[str, tuple[tuple[str, str], ...]] = {
    "coriolis": (("a_y", "y_cor"), ("alpha_Rx", "y_cor")),
    "actuation": (("alpha_Rz", "y_act"),),
    "in-plane": (("a_x", "y_act"), ("a_z", "y_act"), ("alpha_Ry", "y_act")),
}

#: Each mode is searched for within this factor of its model frequency (Table 1's largest
#: model/experiment gap is 274/238 = 1.15), and no closer than halfway to its neighbours of the same type.
MAX_MATCH_RATIO = 1.3


@dataclass(frozen=True)
class IdentifiedMode:
    mode: int
    model_hz: float
    estimate: ModeEstimate | None


def identify_table1(cs: CrossSpectrum, nominal: ModalModel, params: IdentificationParams) -> list[IdentifiedMode]:
    """Identify the tube's resonances in the measured FRFs and match them to the nominal modes by type."""
    out: dict[int, IdentifiedMode] = {}
    for mode_type, pairs in IDENTIFICATION_PATHS.items():
        wanted = [i for i, t in enumerate(nominal.mode_types) if t == mode_type]
        if not wanted:
            continue
        bands = search_bands(nominal.frequencies_hz[wanted], params)
        for i, band in zip(wanted, bands, strict=True):
            try:
                (found,) = identify_from_spectrum(cs, list(pairs), params, bands=[band])
            except ValueError:
                found = None  # no resolvable peak in the band: reported as not identified
            out[i] = IdentifiedMode(i + 1, float(nominal.frequencies_hz[i]), found)
    return [out[i] for i in sorted(out)]


def search_bands(f_model_hz: np.ndarray, params: IdentificationParams) -> list[tuple[float, float]]:
    """A search band per model mode: f / r ... f * r (r = :data:`MAX_MATCH_RATIO`), split at the geometric
    mean between neighbouring modes of the same group and clipped to the identification range."""
    f = np.asarray(f_model_hz, dtype=float)
    order = np.argsort(f)
    bands: list[tuple[float, float]] = [(0.0, 0.0)] * f.size
    for rank, k in enumerate(order):
        lo, hi = f[k] / MAX_MATCH_RATIO, f[k] * MAX_MATCH_RATIO
        if rank > 0:
            lo = max(lo, float(np.sqrt(f[k] * f[order[rank - 1]])))
        if rank < f.size - 1:
            hi = min(hi, float(np.sqrt(f[k] * f[order[rank + 1]])))
        bands[k] = (max(lo, params.f_min_hz), min(hi, params.f_max_hz))
    return bands


def table1(setup: LabSetup, broadband: RunResult) -> dict[str, Any]:
    """Table 1: natural frequencies of the nominal model and identified from the broadband run."""
    params = build(IdentificationParams, setup.cfg["estimator"]["identification"], "estimator.identification")
    modes = identify_table1(broadband.estimate.spectrum, setup.nominal, params)
    rows = []
    for m in modes:
        k = m.mode - 1
        est = m.estimate
        rows.append({
            "mode": m.mode,
            "description": paper_data.TABLE1_DESCRIPTIONS[k] if k < len(paper_data.TABLE1_DESCRIPTIONS) else "",
            "type": setup.nominal.mode_types[k],
            "paper_model_hz": float(paper_data.TABLE1_MODEL_HZ[k]),
            "paper_experiment_hz": float(paper_data.TABLE1_EXPERIMENT_HZ[k]),
            "model_hz": m.model_hz,
            "experiment_hz": None if est is None else est.frequency_hz,
            "experiment_std_hz": None if est is None else est.frequency_std_hz,
            "experiment_damping_ratio": None if est is None else est.damping_ratio,
            "as_built_hz": float(setup.as_built.frequencies_hz[k]),
        })
    return {"model": setup.nominal.name, "source_run": broadband.spec.name, "modes": rows}


def psd_matrix_for_eq29(cs: CrossSpectrum, f_range_hz: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The measured 6x6 casing-acceleration cross-spectrum in Eq. 29's convention, phi[i, j] = E[A_i conj A_j].

    The estimator's G[i, j] = E[conj(X_i) X_j] is its transpose. Frequencies are cut to ``f_range_hz``
    (outside it the accelerometers see only their noise).
    """
    idx = [cs.index(a) for a in CASING_AXES]
    keep = (cs.f_hz >= f_range_hz[0]) & (cs.f_hz <= f_range_hz[1])
    g = cs.g[np.ix_(idx, idx)][:, :, keep]
    return cs.f_hz[keep], np.transpose(g, (1, 0, 2))


def table2(setup: LabSetup, runs: Sequence[RunResult]) -> dict[str, Any]:
    """Table 2: measured RMS Delta-phi against the Eq. 29 estimate from the measured accelerations.

    Eq. 29 uses the nominal model's transmissibility and drive frequency, the instrument's measured drive
    amplitude |y_act|, the demodulator's low-pass filter, and the measured 6x6 acceleration cross-spectrum.
    """
    base = build(PhaseErrorParams, setup.cfg["analysis"]["phase_error"], "analysis.phase_error")
    grid = build(FrequencyGridParams, setup.cfg["analysis"]["transmissibility"], "analysis.transmissibility")
    rows = []
    for run in runs:
        est = run.estimate
        f, phi = psd_matrix_for_eq29(est.spectrum, (grid.f_min_hz, grid.f_max_hz))
        params = PhaseErrorParams(est.drive_amplitude_m, setup.fs_hz, base.sidebands, base.grid)
        # F(nu) of Eq. 28 is centred on the model's own omega_3, as in the paper: the model predicts the
        # error of a meter that is the model. (Centring it on the measured drive frequency instead
        # evaluates the nominal T_ycor 1.3 Hz above its own mode 3, ~3.5 % low for this hardware.)
        model = rms_phase_error(setup.nominal, f, phi, params, setup.lowpass,
                                sensitivity_rad_s_per_kg=setup.sensitivity_rad_s_per_kg)
        a_z = est.spectrum.psd("a_z")
        band = (est.spectrum.f_hz >= grid.f_min_hz) & (est.spectrum.f_hz <= grid.f_max_hz)
        a_z_rms = float(np.sqrt(np.trapezoid(a_z[band], est.spectrum.f_hz[band])))
        rows.append({
            "experiment": run.spec.experiment,
            "a_z_rms_m_s2": a_z_rms,
            "a_z_rms_target_m_s2": float(run.spec.casing_rms[2]),
            "measured_rms_rad": est.delta_phi_rms_rad,
            "model_rms_rad": model.sigma_rad,
            "measured_flow_rms_kg_s": est.delta_phi_rms_rad / abs(setup.sensitivity_rad_s_per_kg),
            "model_flow_rms_kg_s": model.flow_error_kg_s,
            "drive_frequency_hz": est.drive_frequency_hz,
            "drive_amplitude_m": est.drive_amplitude_m,
        })
    ref = rows[0]["measured_rms_rad"] if rows else float("nan")
    paper = {int(e): (float(m), float(p)) for e, m, p in zip(
        paper_data.TABLE2_EXPERIMENT, paper_data.TABLE2_MEASURED_NORM, paper_data.TABLE2_MODEL_NORM, strict=True)}
    for r in rows:
        r["measured_norm"] = r["measured_rms_rad"] / ref
        r["model_norm"] = r["model_rms_rad"] / ref
        r["paper_measured_norm"], r["paper_model_norm"] = paper.get(r["experiment"], (None, None))
    return {"model": setup.nominal.name, "normalised_by": "experiment 1 measured_rms_rad", "experiments": rows}


def campaign_tables(setup: LabSetup, results: Mapping[str, RunResult]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Table 1 (from the broadband run) and Table 2 (from the table2 runs, in order)."""
    t2_runs = sorted((r for r in results.values() if r.spec.kind == "table2"), key=lambda r: r.spec.experiment)
    return table1(setup, results["broadband"]), table2(setup, t2_runs)
