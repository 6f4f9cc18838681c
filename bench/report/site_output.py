"""``bench site``'s files: ``site.json``, ``report.md`` and the PNG figures, written atomically.

Everything is rendered in memory first, then written by :func:`bench.report.output_files.write_files`
(``bench compare``'s writer too): a failure leaves DIR as it was, nothing half-written.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.report.output_files import write_files  # noqa: E402
from estimator.vibration_criteria import VC_CURVES, vc_velocity_rms  # noqa: E402
from meter.modal import CASING_AXES  # noqa: E402

def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _budget_png(a: dict[str, Any]) -> bytes:
    res = a["_plot"]["result"]
    from scipy.integrate import cumulative_trapezoid

    cum = cumulative_trapezoid(res.density_rad2_per_hz, res.f_hz, axis=1, initial=0.0)
    # the fine integration grid has ~10^5 points; a cumulative curve is smooth enough for 2000 on a log axis
    g = np.geomspace(max(res.f_hz[0], res.f_hz[1]), res.f_hz[-1], 2000)
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, name in enumerate(CASING_AXES):
        if cum[i, -1] > 0:
            ax.semilogx(g, np.interp(g, res.f_hz, cum[i]), label=name)
    ax.semilogx(g, np.interp(g, res.f_hz, res.cumulative_rad2), "k", lw=2, label="total (with cross terms)")
    b = a["_plot"]["budget"]
    ax.plot(b.edges_hz[1:], b.cumulative_rad2 + np.interp(b.edges_hz[0], res.f_hz, res.cumulative_rad2), "k.",
            label="at the 1/3-octave upper edges")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("cumulative variance of Delta-phi [rad^2]")
    ax.set_title("Error budget (Eq. 29, full cross-spectrum)")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _vc_png(a: dict[str, Any]) -> bytes:
    vc = a["_plot"]["vc"]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.loglog(vc.centres_hz, vc.velocity_rms_m_s * 1e6, "ko-", label="site (worst translation)")
    f = vc.centres_hz[(vc.centres_hz >= 1) & (vc.centres_hz <= 80)]
    for name, c in VC_CURVES.items():
        ff = f[(f >= c.f_min_hz) & (f <= c.f_max_hz)]
        if ff.size:
            ax.loglog(ff, vc_velocity_rms(name, ff) * 1e6, lw=0.8, label=name)
    ax.set_xlabel("1/3-octave centre [Hz]")
    ax.set_ylabel("RMS velocity [um/s]")
    ax.set_title(f"VC class met in every band: {vc.overall or 'none'}")
    ax.legend(fontsize=6, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _tradeoff_png(a: dict[str, Any]) -> bytes:
    rows = a["lowpass_tradeoff"]
    fig, ax = plt.subplots(figsize=(7, 4))
    for order in sorted({r["order"] for r in rows}):
        rr = [r for r in rows if r["order"] == order]
        ax.loglog([r["rise_time_10_90_s"] for r in rr], [r["rms_flow_error_g_per_h"] for r in rr], "o-",
                  label=f"order {order}")
        for r in rr:
            ax.annotate(f"{r['cutoff_hz']:g} Hz", (r["rise_time_10_90_s"], r["rms_flow_error_g_per_h"]), fontsize=6)
    if a.get("response_time_limit_s") is not None:
        ax.axvline(a["response_time_limit_s"], color="r", ls="--", label="response-time limit")
    ax.set_xlabel("10-90 % step-response time [s]")
    ax.set_ylabel("RMS flow error [g/h]")
    ax.set_title("Demodulator low-pass trade-off")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _time_png(a: dict[str, Any]) -> bytes:
    t = a["over_time"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(np.asarray(t["start_s"]) / 60.0, t["flow_error_g_per_h"], ".-")
    key = next(k for k in t if k.startswith("p") and k.endswith("_flow_error_g_per_h"))
    ax.axhline(t[key], color="r", ls="--", label=key.split("_")[0] + " percentile")
    ax.set_xlabel("window start [min]")
    ax.set_ylabel("RMS flow error [g/h]")
    ax.set_title(f"Error over time ({t['window_s']:g} s windows)")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def summary_lines(a: dict[str, Any]) -> list[str]:
    """The few lines ``bench site`` prints."""
    lines = [f"source: {a['source']}", f"model: {a['model']}, low-pass {a['lowpass']}",
             f"rms phase error: {a['rms_phase_error_rad']:.4g} rad (diagonal only: "
             f"{a['rms_phase_error_diagonal_only_rad']:.4g} rad)",
             f"rms flow error: {a['rms_flow_error_kg_s']:.4g} kg/s = {a['rms_flow_error_g_per_h']:.4g} g/h"]
    if "one_dof" in a:
        d = a["one_dof"]
        lines.append(f"1-D reduction (Section 5.1): rms phase error {d['rms_phase_error_rad']:.4g} rad, rms flow error "
                     f"{d['rms_flow_error_g_per_h']:.4g} g/h: {d['relative_error']:+.1%} relative to the full model")
    if "rms_flow_error_percent_of_full_scale" in a:
        lines.append(f"rms flow error: {a['rms_flow_error_percent_of_full_scale']:.4g} % of full scale")
    lines.append(f"VC class met in every band: {a['vc_class']['overall'] or 'none'}")
    if "best_filter" in a:
        b = a["best_filter"]
        lines.append(f"best low-pass within {a['response_time_limit_s']:g} s: " + (
            "none" if b is None else f"{b['kind']} order {b['order']}, {b['cutoff_hz']:g} Hz: "
            f"{b['rms_flow_error_g_per_h']:.4g} g/h, rise time {b['rise_time_10_90_s']:.3g} s"))
    if "over_time" in a:
        t = a["over_time"]
        key = next(k for k in t if k.startswith("p") and k.endswith("_flow_error_g_per_h"))
        lines.append(f"over time: {t['windows']} windows of {t['window_s']:g} s, {key.split('_')[0]} "
                     f"{t[key]:.4g} g/h, worst {t['worst_flow_error_g_per_h']:.4g} g/h at "
                     f"{t['worst_window_start_s']:g} s")
    if "verify" in a:
        v = a["verify"]
        lines.append(f"verify: measured rms delta-phi {v['corrected_rms_rad']:.4g} rad (raw "
                     f"{v['delta_phi_rms_rad']:.4g}, background {v['background_rms_rad']:.4g}) vs predicted "
                     f"{a['rms_phase_error_rad']:.4g} rad: ratio {v['measured_over_predicted']:.4f}")
    if "pass" in a:
        why = f"{a['rms_flow_error_g_per_h']:.4g} g/h over the whole record"
        if "over_time" in a:
            t = a["over_time"]
            key = next(k for k in t if k.startswith("p") and k.endswith("_flow_error_g_per_h"))
            why += f", {key.split('_')[0]} of the windows {t[key]:.4g} g/h"
        lines.append(f"{'PASS' if a['pass'] else 'FAIL'}: {why}, against the limit {a['limit_g_per_h']:g} g/h")
    lines += [f"note: {n}" for n in a["notes"]]
    return lines


def _report_md(a: dict[str, Any], figures: list[str]) -> str:
    out = ["# Site assessment", "", *[f"- {line}" for line in summary_lines(a)], ""]
    out += ["## Variance share by direction (auto terms; the rest is cross terms)", "",
            "| direction | share |", "|---|---|"]
    out += [f"| {k} | {v:.3f} |" for k, v in a["variance_share"].items()]
    out += [f"| cross terms | {a['cross_terms_variance_share']:.3f} |", ""]
    if "one_dof" in a:
        d = a["one_dof"]
        out += ["## The paper's 1-D reduction beside the full model (Section 5.1)", "",
                "A mass-spring model with the modal mass and stiffness of the first Coriolis mode "
                f"({d['modal_mass_kg']:.4g} kg, {d['modal_stiffness_n_m']:.4g} N/m), fed with a_y at the height "
                f"where that mode's rotation term vanishes ({d['origin_height_m'] * 1e3:.2f} mm above the model's "
                "origin; the measured cross-spectrum moved there rigidly), with the full model's f3, low-pass and S.",
                "", "| model | RMS phase error [rad] | RMS flow error [g/h] | relative to the full model |",
                "|---|---:|---:|---:|",
                f"| full ({a['model']}, six directions, cross-spectrum) | {a['rms_phase_error_rad']:.4e} | "
                f"{a['rms_flow_error_g_per_h']:.4g} | |",
                f"| 1-D reduction | {d['rms_phase_error_rad']:.4e} | {d['rms_flow_error_g_per_h']:.4g} | "
                f"{d['relative_error']:+.1%} |", ""]
    out += ["## Error budget per 1/3 octave (rad^2)", "", "| centre [Hz] | " + " | ".join(CASING_AXES)
            + " | cross | VC met |", "|---" * 9 + "|"]
    vc = {round(b["centre_hz"], 6): b["met"] for b in a["vc_class"]["per_band"]}
    b = a["budget"]
    for k, c in enumerate(b["band_centres_hz"]):
        vals = [b["direction_variance_rad2"][ax][k] for ax in CASING_AXES]
        out.append(f"| {c:.4g} | " + " | ".join(f"{v:.3g}" for v in vals) + f" | {b['cross_variance_rad2'][k]:.3g} | "
                   + _met(vc, c) + " |")
    out += ["", "## Low-pass trade-off", "", "| kind | order | cut-off [Hz] | RMS flow error [g/h] | 10-90 % rise [s] |",
            "|---|---|---|---|---|"]
    out += [f"| {r['kind']} | {r['order']} | {r['cutoff_hz']:g} | {r['rms_flow_error_g_per_h']:.4g} | "
            f"{r['rise_time_10_90_s']:.3g} |" for r in a["lowpass_tradeoff"]]
    out += ["", *[f"![{f}]({f})" for f in figures], ""]
    return "\n".join(out)


def _met(vc: dict[float, str | None], centre: float) -> str:
    key = round(centre, 6)
    if key not in vc:
        return "(no curve defined)"
    return vc[key] or "none of the curves defined here"


def _json_ready(a: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in a.items() if not k.startswith("_")}


def write_site_outputs(a: dict[str, Any], out_dir: Path) -> list[Path]:
    """Write site.json, report.md and the figures into ``out_dir`` atomically; returns the paths."""
    figures = {"budget.png": _budget_png(a), "vc_class.png": _vc_png(a), "tradeoff.png": _tradeoff_png(a)}
    if "over_time" in a:
        figures["over_time.png"] = _time_png(a)
    files: dict[str, str | bytes] = {
        "site.json": json.dumps(_json_ready(a), indent=1, allow_nan=True) + "\n",
        "report.md": _report_md(a, list(figures)),
        **figures,
    }
    return write_files(Path(out_dir), files)
