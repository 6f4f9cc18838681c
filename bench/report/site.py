"""``bench site``: is this place good enough for this meter? Measurement and assessment (no file output here).

1. :func:`measure_site`: the checked casing accelerations of the recordings (:func:`open_site_stream`) go
   through a streaming Welch estimator (:mod:`estimator.welch`) per record, giving the 6x6 cross-spectrum of
   the whole measurement; records at least ``windows_from_s`` long also get one Eq. 29 value per time
   window (:class:`estimator.site_assessment.Eq29Operator` on each window's cross-spectrum).
   :func:`record_spectrum` is the same pass without the windows (``bench compare --site RECORD``).
2. :func:`assess_site`: Eq. 29 with the full cross-spectrum (and the diagonal-only figure beside it) and the
   paper's 1-D reduction beside it (:func:`estimator.design_metrics.disturbance_metrics`, the evaluation
   ``bench compare`` uses too), the
   error budget per direction and 1/3-octave band, the VC class per band, the low-pass trade-off, pass/fail
   against the user's limit, the windowed summary. Everything from the measured spectrum; the model is the
   nominal one of the config.

A PSD file (:func:`read_site_psd`) or a VC curve skips step 1 (independent directions, no time windows).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bench.config import build
from bench.readers.casing_stream import CasingStream
from bench.readers.channel_map import read_channel_map
from bench.readers.params import ClipParams
from bench.readers.psd_files import read_psd_csv
from bench.runs.models import nominal_model
from estimator.design_metrics import G_PER_H_PER_KG_S, disturbance_metrics
from estimator.filter_tradeoff import FilterTradeoffParams, best_filter, filter_tradeoff
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from estimator.site_assessment import (
    Eq29Operator,
    SiteParams,
    error_budget,
    third_octave_bands,
    vc_class_per_band,
    windowed_summary,
)
from estimator.transmissibility import drive_frequency_hz
from estimator.welch import WelchEstimator, WelchParams
from meter.coriolis_modes import sensitivity_harmonic
from meter.lowpass import LowPassParams
from meter.modal import CASING_AXES, ModalModel

@dataclass(frozen=True)
class SiteSpectrum:
    """The measured disturbance: a0's cross-spectrum in Eq. 29's convention phi[i, j] = E[A_i conj A_j].

    Attributes
    ----------
    f_hz : (nf,) array
    phi : (6, 6, nf) complex array [(m/s^2)^2/Hz, ...]
    source : str
    n_averages : int
        Welch segments (0 for a PSD file or a curve).
    fs_hz, duration_s : float
        Recordings' rate and total length (NaN for a PSD file or a curve).
    window_start_s, window_sigma_rad : (nw,) arrays
        Per-window Eq. 29 RMS phase errors (empty if the record is short or not a recording).
    notes : tuple of str
        Assumptions and facts for the report (missing directions, units not stated by the file).
    """

    f_hz: np.ndarray
    phi: np.ndarray
    source: str
    n_averages: int = 0
    fs_hz: float = float("nan")
    duration_s: float = float("nan")
    window_start_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    window_sigma_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    notes: tuple[str, ...] = ()
    records: tuple[dict[str, Any], ...] = ()


@dataclass(frozen=True)
class SiteContext:
    """What the assessment needs from the config: the nominal model and the Eq. 29 settings."""

    model: ModalModel
    phase: PhaseErrorParams
    lowpass: LowPassParams
    site: SiteParams
    tradeoff: FilterTradeoffParams
    flow_kg_s: float
    sensitivity_rad_s_per_kg: float

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], model_name: str | None = None) -> SiteContext:
        model = nominal_model(cfg, model_name)
        flow = float(cfg["experiments"]["flow_kg_s"])
        return cls(model=model,
                   phase=build(PhaseErrorParams, cfg["analysis"]["phase_error"], "analysis.phase_error"),
                   lowpass=build(LowPassParams, cfg["meter"]["lowpass"], "meter.lowpass"),
                   site=build(SiteParams, cfg["site"]["analysis"], "site.analysis"),
                   tradeoff=build(FilterTradeoffParams, cfg["site"]["tradeoff"], "site.tradeoff"),
                   flow_kg_s=flow, sensitivity_rad_s_per_kg=sensitivity_harmonic(model, flow))


def welch_params(site: SiteParams, fs_hz: float) -> WelchParams:
    """The site's Welch settings at ``fs_hz``: segment ``site.segment_samples``, nfft the next power of 2."""
    seg = site.segment_samples(fs_hz)
    return WelchParams(segment_length=seg, overlap_fraction=site.overlap_fraction,
                       nfft=int(2 ** np.ceil(np.log2(seg))))


def _eq29_phi(g: np.ndarray) -> np.ndarray:
    """Welch G[i, j] = E[conj X_i X_j] -> Eq. 29's phi[i, j] = E[A_i conj A_j] (the transpose)."""
    return np.transpose(g, (1, 0, 2))


def open_site_stream(records: Sequence[Path], map_path: Path, cfg: Mapping[str, Any]) -> CasingStream:
    """The checked six casing accelerations of ``records`` through the channel map ``map_path`` (Eq. 30),
    with ``cfg``'s ``[site.clipping]`` and ``[site.analysis]`` checks; raises BadInput on bad input."""
    site = build(SiteParams, cfg["site"]["analysis"], "site.analysis")
    return CasingStream(records, read_channel_map(map_path), build(ClipParams, cfg["site"]["clipping"], "site.clipping"),
                        site.min_record_s, site.f_max_hz)


def measure_site(stream: CasingStream, ctx: SiteContext) -> SiteSpectrum:
    """Stream the recordings once: the whole measurement's cross-spectrum and the per-window errors."""
    windows = stream.info.duration_s >= ctx.site.windows_from_s
    op = (lambda f: Eq29Operator(ctx.model, f, ctx.phase, ctx.lowpass, flow_kg_s=ctx.flow_kg_s).sigma) if windows else None
    return _measure(stream, ctx.site, op)


def record_spectrum(stream: CasingStream, site: SiteParams) -> SiteSpectrum:
    """The whole measurement's cross-spectrum of the recordings, without the (model-dependent) time windows."""
    return _measure(stream, site, None)


def _measure(stream: CasingStream, site: SiteParams,
             window_sigma: Callable[[np.ndarray], Callable[[np.ndarray], float]] | None) -> SiteSpectrum:
    """The Welch pass over the recordings; ``window_sigma(f_hz)`` gives the per-window Eq. 29 (or None: no windows)."""
    fs = stream.info.fs_hz
    wp = welch_params(site, fs)
    f_all = np.fft.rfftfreq(wp.nfft, 1.0 / fs)
    keep = (f_all >= site.f_min_hz) & (f_all <= site.f_max_hz)
    sigma_of = None if window_sigma is None else window_sigma(f_all[keep])
    windows = sigma_of is not None
    win_len = int(round(site.window_s * fs))
    g_sum = np.zeros((6, 6, int(keep.sum())), dtype=complex)
    n_avg = 0
    starts, sigmas = [], []
    t0 = 0  # samples before the current record
    for blocks in stream.records():
        full = WelchEstimator(wp, fs, CASING_AXES)
        win = WelchEstimator(wp, fs, CASING_AXES) if windows else None
        pos = 0  # sample index within the record
        for a0 in blocks:
            full.process(a0)
            k = 0
            while win is not None and k < a0.shape[1]:
                take = min(a0.shape[1] - k, win_len - pos % win_len)
                win.process(a0[:, k:k + take])
                k += take
                pos += take
                if pos % win_len == 0:
                    if win.n_averages >= site.min_averages:
                        starts.append((t0 + pos - win_len) / fs)
                        sigmas.append(sigma_of(_eq29_phi(win.result().g[:, :, keep])))
                    win.reset()
            if win is None:
                pos += a0.shape[1]
        r = full.result()
        g_sum += r.g[:, :, keep] * r.n_averages
        n_avg += r.n_averages
        t0 += pos
    names = ", ".join(str(p.name) for p, *_ in stream.info.records)
    return SiteSpectrum(
        f_hz=f_all[keep], phi=_eq29_phi(g_sum / n_avg), source=f"recording: {names}", n_averages=n_avg,
        fs_hz=fs, duration_s=stream.info.duration_s, window_start_s=np.asarray(starts),
        window_sigma_rad=np.asarray(sigmas), notes=stream.info.notes,
        records=tuple({"file": str(p), "format": fmt, "sample_rate_hz": r, "samples": n}
                      for p, fmt, r, n in stream.info.records))


def read_site_psd(path: Path) -> SiteSpectrum:
    """A six-direction PSD file, CSV (docs/psd-format.md) or UFF 58 (function type 9, ``.uff``/``.unv``);
    directions the UFF file lacks are zero and noted as assumptions. Raises BadInput on a bad file."""
    if path.suffix.lower() in (".uff", ".unv"):
        from bench.readers.psd_uff import read_psd_uff

        psd, missing = read_psd_uff(path)
    else:
        psd, missing = read_psd_csv(path), ()
    spec = psd_spectrum(psd.f_hz, psd.phi, f"psd: {path}")
    return SiteSpectrum(f_hz=spec.f_hz, phi=spec.phi, source=spec.source, notes=spec.notes + tuple(
        f"assumption: {a} = 0 (not in the PSD file)" for a in missing))


def psd_spectrum(f_hz, phi6, source: str) -> SiteSpectrum:
    """A six-direction auto-spectrum (PSD file, VC curve) as a diagonal cross-spectrum."""
    phi = np.asarray(phi6, dtype=float)
    return SiteSpectrum(f_hz=np.asarray(f_hz, dtype=float), phi=np.einsum("ik,ij->ijk", phi, np.eye(6)).astype(complex),
                        source=source, notes=("directions independent (a PSD has no cross-spectra)",))


def _g_h(kg_s: float) -> float:
    return float(kg_s) * G_PER_H_PER_KG_S


def assess_site(spec: SiteSpectrum, ctx: SiteContext, *, limit_g_h: float | None = None,
                response_time_s: float | None = None, full_scale_g_h: float | None = None) -> dict[str, Any]:
    """The whole assessment as a JSON-ready dict (``site.json``), with arrays for the figures under ``"_plot"``."""
    s = ctx.sensitivity_rad_s_per_kg
    dm, cmp = disturbance_metrics(ctx.model, spec.source, spec.f_hz, spec.phi, ctx.phase, ctx.lowpass,
                                  flow_kg_s=ctx.flow_kg_s, sensitivity_rad_s_per_kg=s)
    res = cmp.full
    diag = rms_phase_error(ctx.model, spec.f_hz, np.real(np.einsum("iik->ik", spec.phi)), ctx.phase, ctx.lowpass,
                           flow_kg_s=ctx.flow_kg_s, sensitivity_rad_s_per_kg=s)
    centres, edges = third_octave_bands(max(ctx.site.f_min_hz, spec.f_hz[0]), min(ctx.site.f_max_hz, spec.f_hz[-1]))
    budget = error_budget(res, edges)
    auto = np.real(np.einsum("iik->ik", spec.phi))
    vc = vc_class_per_band(spec.f_hz, auto[:3], centres)
    rows = filter_tradeoff(ctx.model, spec.f_hz, spec.phi, ctx.phase, ctx.tradeoff, s, flow_kg_s=ctx.flow_kg_s)
    best = best_filter(rows, response_time_s) if response_time_s is not None else None
    flow_g_h = _g_h(res.flow_error_kg_s)
    out: dict[str, Any] = {
        "source": spec.source,
        "model": ctx.model.name,
        "drive_frequency_hz": drive_frequency_hz(ctx.model),
        "lowpass": f"{ctx.lowpass.kind} order {ctx.lowpass.order}, cut-off {ctx.lowpass.cutoff_hz} Hz",
        "sensitivity_rad_s_per_kg": s,
        "frequency_range_hz": [float(spec.f_hz[0]), float(spec.f_hz[-1])],
        "rms_phase_error_rad": res.sigma_rad,
        "rms_flow_error_kg_s": res.flow_error_kg_s,
        "rms_flow_error_g_per_h": flow_g_h,
        "rms_phase_error_diagonal_only_rad": diag.sigma_rad,
        "cross_terms_variance_share": dm.variance_share["cross"],
        "variance_share": {a: dm.variance_share[a] for a in CASING_AXES},
        "one_dof": {
            "rms_phase_error_rad": dm.one_dof_sigma_rad,
            "rms_flow_error_kg_s": dm.one_dof_flow_error_kg_s,
            "rms_flow_error_g_per_h": _g_h(dm.one_dof_flow_error_kg_s),
            "relative_error": dm.one_dof_relative_error,
            "modal_mass_kg": cmp.reduction.mass_kg,
            "modal_stiffness_n_m": cmp.reduction.stiffness_n_m,
            "origin_height_m": float(cmp.reduction.origin_shift_m[2]),
        },
        "notes": list(spec.notes),
    }
    if full_scale_g_h is not None:
        out["rms_flow_error_percent_of_full_scale"] = 100.0 * flow_g_h / full_scale_g_h
    if spec.n_averages:
        out["recording"] = {"duration_s": spec.duration_s, "sample_rate_hz": spec.fs_hz,
                            "welch_averages": spec.n_averages, "files": list(spec.records)}
    out["budget"] = {
        "band_centres_hz": centres.tolist(),
        "direction_variance_rad2": {a: budget.direction_rad2[i].tolist() for i, a in enumerate(CASING_AXES)},
        "cross_variance_rad2": budget.cross_rad2.tolist(),
        "outside_bands_rad2": budget.outside_rad2,
    }
    out["vc_class"] = {
        "overall": vc.overall,
        "per_band": [{"centre_hz": float(c), "velocity_rms_m_s": float(v), "direction": d, "met": m}
                     for c, v, d, m, ok in zip(vc.centres_hz, vc.velocity_rms_m_s, vc.worst_direction, vc.met,
                                               vc.defined, strict=True) if ok],
    }
    out["lowpass_tradeoff"] = [
        {"kind": r.lowpass.kind, "order": r.lowpass.order, "cutoff_hz": r.lowpass.cutoff_hz,
         "rms_phase_error_rad": r.sigma_rad, "rms_flow_error_g_per_h": _g_h(r.flow_error_kg_s),
         "rise_time_10_90_s": r.rise_time_s} for r in rows]
    if response_time_s is not None:
        out["response_time_limit_s"] = response_time_s
        out["best_filter"] = None if best is None else {
            "kind": best.lowpass.kind, "order": best.lowpass.order, "cutoff_hz": best.lowpass.cutoff_hz,
            "rms_flow_error_g_per_h": _g_h(best.flow_error_kg_s), "rise_time_10_90_s": best.rise_time_s}
    if spec.window_sigma_rad.size:
        w = windowed_summary(spec.window_start_s, spec.window_sigma_rad, ctx.site.percentile)
        out["over_time"] = {
            "window_s": ctx.site.window_s, "windows": int(w.sigma_rad.size),
            f"p{w.percentile:g}_flow_error_g_per_h": _g_h(w.percentile_rad / abs(s)),
            "worst_window_start_s": float(w.start_s[w.worst_index]),
            "worst_flow_error_g_per_h": _g_h(w.sigma_rad[w.worst_index] / abs(s)),
            "flow_error_g_per_h": [_g_h(x / abs(s)) for x in w.sigma_rad],
            "start_s": w.start_s.tolist(),
        }
    if limit_g_h is not None:
        # sites are not stationary: with windows, the percentile of the windows must meet the limit too
        out["limit_g_per_h"] = limit_g_h
        p_key = next((k for k in out.get("over_time", {}) if k.endswith("_flow_error_g_per_h") and k[0] == "p"), None)
        out["pass_whole_record"] = bool(flow_g_h <= limit_g_h)
        out["pass"] = out["pass_whole_record"] and (p_key is None or out["over_time"][p_key] <= limit_g_h)
    out["_plot"] = {"result": res, "budget": budget, "vc": vc, "tradeoff": rows, "best": best, "spectrum": spec}
    return out
