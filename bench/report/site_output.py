"""``bench site``'s files: ``site.json``, ``report.md`` and the PNG figures, written atomically.

Everything is rendered into a temporary folder next to DIR first; only when every file is complete are
they moved into DIR (``os.replace`` per file, atomic on one file system). A failure before that leaves DIR
as it was: nothing half-written.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from estimator.vibration_criteria import VC_CURVES, vc_velocity_rms  # noqa: E402
from meter.modal import CASING_AXES  # noqa: E402

def _budget_png(path: Path, a: dict[str, Any]) -> None:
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _vc_png(path: Path, a: dict[str, Any]) -> None:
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _tradeoff_png(path: Path, a: dict[str, Any]) -> None:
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _time_png(path: Path, a: dict[str, Any]) -> None:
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary_lines(a: dict[str, Any]) -> list[str]:
    """The few lines ``bench site`` prints."""
    lines = [f"source: {a['source']}", f"model: {a['model']}, low-pass {a['lowpass']}",
             f"rms phase error: {a['rms_phase_error_rad']:.4g} rad (diagonal only: "
             f"{a['rms_phase_error_diagonal_only_rad']:.4g} rad)",
             f"rms flow error: {a['rms_flow_error_kg_s']:.4g} kg/s = {a['rms_flow_error_g_per_h']:.4g} g/h"]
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
    out_dir = Path(out_dir)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    try:
        figures = ["budget.png", "vc_class.png", "tradeoff.png"]
        _budget_png(tmp / "budget.png", a)
        _vc_png(tmp / "vc_class.png", a)
        _tradeoff_png(tmp / "tradeoff.png", a)
        if "over_time" in a:
            _time_png(tmp / "over_time.png", a)
            figures.append("over_time.png")
        (tmp / "site.json").write_text(json.dumps(_json_ready(a), indent=1, allow_nan=True) + "\n", encoding="utf-8")
        (tmp / "report.md").write_text(_report_md(a, figures), encoding="utf-8")
        out_dir.mkdir(parents=True, exist_ok=True)
        written = []
        for name in ["site.json", "report.md", *figures]:
            os.replace(tmp / name, out_dir / name)
            written.append(out_dir / name)
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
