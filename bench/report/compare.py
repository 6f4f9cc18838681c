"""``bench compare``: meter designs side by side on the same disturbances, and the design optimisation.

A design is a config file (any subset of the defaults): the model (``[model] name``, ``[fem]`` with any
geometry change, the casing origin ``[fem] origin_m``), the instrument as built (``[meter.as_built]``,
``[meter] hardware_model``) and the demodulator low-pass (``[meter.lowpass]``). Per design the report gives
the nominal model's modes, S, the low-pass's response time and, per disturbance, the RMS phase and flow
error (Eq. 29) with the 1-D reduction beside them, and the instrument as built (its tube, divided by the
nominal S it is calibrated with). The flow error decides.

The disturbances are built once, from the first design's ``[analysis.vc]`` (a VC curve) or from a site
file: a six-direction PSD (CSV or UFF 58) or, with a channel map, recordings (TDMS, UFF 58, WAV/FLAC, CSV,
NPZ) turned into the six casing accelerations and their full 6x6 cross-spectrum by ``bench site``'s own
code (:func:`bench.report.site.open_site_stream`, :func:`bench.report.site.record_spectrum`, with the first
design's ``[site]``). They are taken as the casing acceleration about each design's own origin (for a
recording: the map's ``origin_m``). Each design's Eq. 29 and 1-D reduction come from
:func:`estimator.design_metrics.disturbance_metrics`, the evaluation ``bench site`` uses, so both commands
give the same numbers for the same site and design. Everything is computed
before anything is written; :func:`bench.report.output_files.write_files` (``bench site``'s writer too) then
moves the files into DIR, so a failure leaves no half-written file.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.config import ConfigError, build, load_config  # noqa: E402
from bench.errors import BadInput  # noqa: E402
from bench.report.output_files import write_files  # noqa: E402
from bench.report.site import open_site_stream, read_site_psd, record_spectrum  # noqa: E402
from bench.runs.models import nominal_model  # noqa: E402
from estimator.design_metrics import G_PER_H_PER_KG_S, DesignMetrics, design_metrics  # noqa: E402
from estimator.rms_error import PhaseErrorParams  # noqa: E402
from estimator.site_assessment import SiteParams  # noqa: E402
from estimator.transmissibility import FrequencyGridParams, phase_transmissibility  # noqa: E402
from estimator.vibration_criteria import VcSpectrumParams, vc_curve, vc_psd6  # noqa: E402
from meter.as_built import AsBuiltParams, as_built_model  # noqa: E402
from meter.lowpass import LowPassParams  # noqa: E402
from meter.modal import CASING_AXES, ModalModel  # noqa: E402
from meter.one_dof import one_dof_reduction  # noqa: E402

@dataclass(frozen=True)
class Disturbance:
    """One casing-acceleration spectrum: ``name``, f_hz (nf,), phi (6, nf) or (6, 6, nf) about the origin,
    and ``notes`` (assumptions, e.g. directions a recording's map does not measure)."""

    name: str
    f_hz: np.ndarray
    phi: np.ndarray
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Design:
    """One design: its label (the config file's name), config tree, nominal model and instrument as built."""

    label: str
    cfg: Mapping[str, Any]
    model: ModalModel
    as_built: ModalModel
    lowpass: LowPassParams
    phase_error: PhaseErrorParams
    flow_kg_s: float = 0.0


# ------------------------------------------------------------------------------------------- inputs
#: Suffixes of the six-direction PSD files ``--site`` takes without a channel map.
PSD_SUFFIXES = (".csv", ".uff", ".unv")


def site_disturbance(path: Path, map_path: Path | None = None, cfg: Mapping[str, Any] | None = None) -> Disturbance:
    """The disturbance of a site file.

    Without ``map_path``: a six-direction PSD (CSV, docs/psd-format.md, or UFF 58 function type 9). With
    it: a recording, through ``bench site``'s reading and Welch pass with ``cfg``'s ``[site]`` (default:
    the defaults), giving the full 6x6 cross-spectrum of the casing accelerations about the map's origin.
    """
    if map_path is None:
        if path.suffix.lower() not in PSD_SUFFIXES:
            raise BadInput(f"--site {str(path)!r}: not a PSD file ({', '.join(PSD_SUFFIXES)}: docs/psd-format.md, "
                           "UFF 58); a recording (TDMS, UFF 58, WAV/FLAC, CSV, NPZ) needs --map MAP.toml")
        spec = read_site_psd(path)
        # a PSD has independent directions: keep them as (6, nf) auto-spectra (the --optimise check needs them)
        return Disturbance(f"psd:{path.name}", spec.f_hz, np.real(np.einsum("iik->ik", spec.phi)), spec.notes)
    cfg = load_config(None) if cfg is None else cfg
    spec = record_spectrum(open_site_stream([path], map_path, cfg), build(SiteParams, cfg["site"]["analysis"],
                                                                        "site.analysis"))
    if spec.f_hz.size < 2:
        raise BadInput(f"--site {str(path)!r}: fewer than two frequencies in the analysed range")
    return Disturbance(f"rec:{path.name}", spec.f_hz, spec.phi, spec.notes)


def vc_disturbance(name: str, cfg: Mapping[str, Any]) -> Disturbance:
    """The six-direction PSD of VC curve ``name`` per ``cfg``'s ``[analysis.vc]``."""
    try:
        curve = vc_curve(name)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    f, phi = vc_psd6(curve.name, build(VcSpectrumParams, cfg["analysis"]["vc"], "analysis.vc"))
    return Disturbance(f"vc:{curve.name}", f, phi)


def load_design(path: Path, overrides: Mapping[str, Any] | None = None, label: str | None = None) -> Design:
    """A design from its config file (``None``: the defaults) and optional overrides of the tree."""
    cfg = load_config(path, overrides)
    model = nominal_model(cfg)
    hardware = nominal_model(cfg, cfg["meter"]["hardware_model"])
    as_built_params = build(AsBuiltParams, cfg["meter"]["as_built"], "meter.as_built")
    if as_built_params.natural_frequencies_hz.size != hardware.n_modes:
        raise ConfigError(f"meter.as_built.natural_frequencies_hz has {as_built_params.natural_frequencies_hz.size} "
                          f"values, the {hardware.name} model has {hardware.n_modes} modes")
    return Design(
        label=label or (path.stem if path is not None else "default"),
        cfg=cfg, model=model, as_built=as_built_model(hardware, as_built_params),
        lowpass=build(LowPassParams, cfg["meter"]["lowpass"], "meter.lowpass"),
        phase_error=build(PhaseErrorParams, cfg["analysis"]["phase_error"], "analysis.phase_error"),
        flow_kg_s=float(cfg["experiments"]["flow_kg_s"]),
    )


def unique_labels(paths: Sequence[Path]) -> list[str]:
    """Design labels from the file names, made unique with the parent folder where stems repeat."""
    stems = [p.stem for p in paths]
    return [f"{p.parent.name}/{p.stem}" if stems.count(p.stem) > 1 else p.stem for p in paths]


# ------------------------------------------------------------------------------------------- compute
@dataclass(frozen=True)
class DesignResult:
    """What the comparison computed for one design."""

    design: Design
    nominal: DesignMetrics
    as_built: DesignMetrics | None
    #: Per disturbance (same order as ``nominal.disturbances``): its notes (assumptions of a recording).
    notes: tuple[tuple[str, ...], ...] = ()


def evaluate_design(design: Design, disturbances: Sequence[Disturbance], as_built: bool = True) -> DesignResult:
    """Nominal (and, if ``as_built``, the built instrument's) metrics of ``design`` on every disturbance."""
    d = [(x.name, x.f_hz, x.phi) for x in disturbances]
    nominal = design_metrics(design.model, d, design.phase_error, design.lowpass, flow_kg_s=design.flow_kg_s)
    built = None if not as_built else design_metrics(
        design.as_built, d, design.phase_error, design.lowpass, flow_kg_s=design.flow_kg_s,
        sensitivity_rad_s_per_kg=nominal.sensitivity_rad_s_per_kg)
    return DesignResult(design, nominal, built, tuple(x.notes for x in disturbances))


def _metrics_json(m: DesignMetrics) -> dict[str, Any]:
    return {
        "model": m.model,
        "modes": [{"mode": i + 1, "frequency_hz": float(f), "type": t}
                  for i, (f, t) in enumerate(zip(m.frequencies_hz, m.mode_types, strict=True))],
        "drive_frequency_hz": m.f3_hz,
        "sensitivity_rad_s_per_kg": m.sensitivity_rad_s_per_kg,
        "lowpass_response_time_10_90_s": m.response_time_s,
        "one_dof": {"modal_mass_kg": m.one_dof_mass_kg, "modal_stiffness_n_m": m.one_dof_stiffness_n_m,
                    "origin_height_m": m.one_dof_origin_z_m},
        "disturbances": [
            {"disturbance": r.name, "rms_phase_error_rad": r.sigma_rad, "rms_flow_error_kg_s": r.flow_error_kg_s,
             "rms_flow_error_g_per_h": r.flow_error_kg_s * G_PER_H_PER_KG_S, "variance_share": r.variance_share,
             "one_dof_rms_phase_error_rad": r.one_dof_sigma_rad,
             "one_dof_rms_flow_error_g_per_h": r.one_dof_flow_error_kg_s * G_PER_H_PER_KG_S,
             "one_dof_relative_error": r.one_dof_relative_error}
            for r in m.disturbances
        ],
    }


def _lowpass_text(lp: LowPassParams) -> str:
    return f"{lp.kind} order {lp.order}, cut-off {lp.cutoff_hz} Hz"


def decisions(results: Sequence[DesignResult]) -> list[dict[str, Any]]:
    """Per disturbance: the design with the lowest flow error (it decides) and the one with the lowest
    phase error, and whether they differ."""
    out = []
    for k, dist in enumerate(results[0].nominal.disturbances):
        flow = [r.nominal.disturbances[k].flow_error_kg_s for r in results]
        phase = [r.nominal.disturbances[k].sigma_rad for r in results]
        best, best_phase = int(np.argmin(flow)), int(np.argmin(phase))
        out.append({
            "disturbance": dist.name,
            "best_design": results[best].design.label,
            "best_rms_flow_error_g_per_h": flow[best] * G_PER_H_PER_KG_S,
            "lowest_phase_error_design": results[best_phase].design.label,
            "phase_error_would_mislead": best != best_phase,
        })
    return out


def comparison_json(results: Sequence[DesignResult]) -> dict[str, Any]:
    return {
        "designs": [
            {"design": r.design.label, "lowpass": _lowpass_text(r.design.lowpass),
             "drive_amplitude_m": r.design.phase_error.drive_amplitude_m,
             "nominal": _metrics_json(r.nominal),
             "as_built": None if r.as_built is None else {"hardware_model": r.design.cfg["meter"]["hardware_model"],
                                                          **_metrics_json(r.as_built)}}
            for r in results
        ],
        "decision": decisions(results),
        "disturbance_notes": _notes(results),
    }


def _notes(results: Sequence[DesignResult]) -> dict[str, list[str]]:
    """Disturbance name -> its notes, for those that have any."""
    r = results[0]
    return {d.name: list(n) for d, n in zip(r.nominal.disturbances, r.notes, strict=False) if n}


# ------------------------------------------------------------------------------------------- text
def _modes_text(m: DesignMetrics) -> str:
    return ", ".join(f"{f:.1f} {t[0]}" for f, t in zip(m.frequencies_hz, m.mode_types, strict=True))


def summary_lines(results: Sequence[DesignResult]) -> list[str]:
    """The table the command prints (also the head of report.md)."""
    built = all(r.as_built is not None for r in results)
    lines = [f"{'design':<16} {'model':<6} {'f3 [Hz]':>8} {'S [rad s/kg]':>13} {'t10-90 [s]':>10}  modes [Hz] "
             "(c coriolis, i in-plane, a actuation)"]
    for r in results:
        m = r.nominal
        lines.append(f"{r.design.label:<16} {m.model:<6} {m.f3_hz:>8.2f} {m.sensitivity_rad_s_per_kg:>13.1f} "
                     f"{m.response_time_s:>10.4f}  {_modes_text(m)}")
    for k, dist in enumerate(results[0].nominal.disturbances):
        lines.append("")
        lines.append(f"disturbance {dist.name}")
        head = (f"{'design':<16} {'sigma_dphi [rad]':>16} {'flow err [g/h]':>14} {'1-D sigma [rad]':>15} "
                f"{'1-D rel.':>8}")
        lines.append(head + (f" {'as built on':>11} {'flow err [g/h]':>14}" if built else ""))
        for r in results:
            d = r.nominal.disturbances[k]
            line = (f"{r.design.label:<16} {d.sigma_rad:>16.4e} {d.flow_error_kg_s * G_PER_H_PER_KG_S:>14.3f} "
                    f"{d.one_dof_sigma_rad:>15.4e} {d.one_dof_relative_error:>+8.1%}")
            if built:
                b = r.as_built.disturbances[k]
                line += f" {r.design.cfg['meter']['hardware_model']:>11} {b.flow_error_kg_s * G_PER_H_PER_KG_S:>14.3f}"
            lines.append(line)
    lines.append("")
    for dec in decisions(results):
        line = f"{dec['disturbance']}: lowest flow error: {dec['best_design']}"
        if dec["phase_error_would_mislead"]:
            line += f" (the lowest phase error is {dec['lowest_phase_error_design']}'s: the flow error decides)"
        lines.append(line)
    lines += [f"note: {name}: {n}" for name, notes in _notes(results).items() for n in notes]
    return lines


def report_md(results: Sequence[DesignResult], title: str = "Design comparison") -> str:
    out = [f"# {title}", "",
           "Eq. 29 (RMS phase error sigma_dphi) and the RMS flow error sigma_dphi / |S| per design and "
           "disturbance. **The flow error decides, not the phase error**: a stiffer tube moves less under a "
           "casing acceleration (lower phase error) but also twists less per unit flow (lower S, Eq. 20), so "
           "the design with the lowest phase error need not read the flow best.", "",
           "The 1-D reduction (Section 5.1) is the modal mass and stiffness of the first Coriolis mode, fed "
           "with a_y at the origin height where that mode's rotation term vanishes; its error is relative to "
           "the full model. *As built* is the design's virtual instrument as the bench builds it: the model "
           "`[meter] hardware_model` names (it may differ from the design's model) with `[meter.as_built]` "
           "(natural frequencies, sensor gain mismatch, crosstalk), divided by the nominal S it is calibrated "
           "with.", ""]
    for r in results:
        m, d = r.nominal, r.design
        out += [f"## {d.label}", "",
                f"- model: {m.model}; drive frequency f3 = {m.f3_hz:.2f} Hz; S = {m.sensitivity_rad_s_per_kg:.2f} "
                f"rad s/kg; drive amplitude |y_act| = {d.phase_error.drive_amplitude_m:g} m",
                f"- demodulator low-pass: {_lowpass_text(d.lowpass)}; 10-90 % step-response time "
                f"{m.response_time_s * 1e3:.1f} ms",
                f"- 1-D reduction: modal mass {m.one_dof_mass_kg:.4g} kg, stiffness {m.one_dof_stiffness_n_m:.4g} N/m, "
                f"a_y taken {m.one_dof_origin_z_m * 1e3:.2f} mm above the model's origin",
                ]
        b = r.as_built
        if b is not None:
            out += [f"- as built: on the {d.cfg['meter']['hardware_model']} model with `[meter.as_built]`", "",
                    "| mode | f [Hz] | type | as built f [Hz] |", "|---:|---:|---|---:|"]
        else:
            out += ["", "| mode | f [Hz] | type |", "|---:|---:|---|"]
        for i, (f, t) in enumerate(zip(m.frequencies_hz, m.mode_types, strict=True)):
            row = f"| {i + 1} | {f:.2f} | {t} |"
            if b is not None:
                row += f" {b.frequencies_hz[i]:.2f} |" if i < b.frequencies_hz.size else " |"
            out.append(row)
        head = ("| disturbance | sigma_dphi [rad] | flow error [g/h] | 1-D sigma_dphi [rad] | 1-D flow error [g/h] "
                "| 1-D rel. error |")
        out += ["", head + (" as built sigma_dphi [rad] | as built flow error [g/h] |" if b is not None else ""),
                "|---|---:|---:|---:|---:|---:|" + ("---:|---:|" if b is not None else "")]
        for k, x in enumerate(m.disturbances):
            row = (f"| {x.name} | {x.sigma_rad:.4e} | {x.flow_error_kg_s * G_PER_H_PER_KG_S:.3f} | "
                   f"{x.one_dof_sigma_rad:.4e} | {x.one_dof_flow_error_kg_s * G_PER_H_PER_KG_S:.3f} | "
                   f"{x.one_dof_relative_error:+.1%} |")
            if b is not None:
                y = b.disturbances[k]
                row += f" {y.sigma_rad:.4e} | {y.flow_error_kg_s * G_PER_H_PER_KG_S:.3f} |"
            out.append(row)
        out.append("")
    out += ["## Decision", ""]
    for dec in decisions(results):
        text = (f"- {dec['disturbance']}: **{dec['best_design']}** has the lowest flow error "
                f"({dec['best_rms_flow_error_g_per_h']:.3f} g/h)")
        if dec["phase_error_would_mislead"]:
            text += (f"; the lowest phase error is {dec['lowest_phase_error_design']}'s, which the phase alone "
                     "would have picked")
        out.append(text + ".")
    notes = _notes(results)
    if notes:
        out += ["", "## Notes on the disturbances", ""]
        out += [f"- {name}: {n}" for name, ns in notes.items() for n in ns]
    out += ["", "![|T_dphi,a0|](transmissibility.png)", ""]
    return "\n".join(out)


# ------------------------------------------------------------------------------------------- figure
def transmissibility_png(results: Sequence[DesignResult]) -> bytes:
    """Overlaid |T_dphi,a0| (Eq. 28) of every design, one panel per casing direction, with the 1-D
    reduction's a_y path dashed; PNG bytes."""
    r0 = results[0].design
    grid = build(FrequencyGridParams, r0.cfg["analysis"]["transmissibility"], "analysis.transmissibility")
    f = np.geomspace(grid.f_min_hz, grid.f_max_hz, min(grid.n_points, 8000))
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, r in enumerate(results):
        colour = colours[k % len(colours)]  # one colour per design in every panel
        d = r.design
        pe = d.phase_error
        t = np.abs(phase_transmissibility(d.model, f, pe.drive_amplitude_m, d.lowpass, pe.sample_rate_hz))
        red = one_dof_reduction(d.model)
        t1 = np.abs(phase_transmissibility(red.as_modal_model(), f, pe.drive_amplitude_m, d.lowpass,
                                           pe.sample_rate_hz, f3_hz=r.nominal.f3_hz))
        for c, ax in enumerate(axes.flat):
            if np.any(t[c] > 0):
                ax.loglog(f, t[c], color=colour, label=d.label)
                if c == CASING_AXES.index("a_y"):
                    ax.loglog(f, t1[c], "--", color=colour, label=f"{d.label} 1-D")
    for c, ax in enumerate(axes.flat):
        unit = "rad/(m/s^2)" if c < 3 else "rad/(rad/s^2)"
        ax.set(title=f"|T dphi, {CASING_AXES[c]}|", ylabel=unit)
        ax.grid(True, which="both", alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no coupling", transform=ax.transAxes, ha="center")
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    fig.suptitle("Phase transmissibility |T_dphi,a0| (Eq. 28) per design")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


# ------------------------------------------------------------------------------------------- output
def compare_files(results: Sequence[DesignResult]) -> dict[str, str | bytes]:
    """compare.json, report.md and transmissibility.png of a comparison, in memory."""
    return {
        "compare.json": json.dumps(comparison_json(results), indent=2) + "\n",
        "report.md": report_md(results) + "\n",
        "transmissibility.png": transmissibility_png(results),
    }


def overrides_from_dotted(values: Mapping[str, float], section: str = "fem") -> dict[str, Any]:
    """{"geometry.height_m": v} -> {"fem": {"geometry": {"height_m": v}}} (a config override tree)."""
    tree: dict[str, Any] = {}
    for key, value in values.items():
        node = tree.setdefault(section, {})
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = float(value)
    return tree


__all__ = ["Design", "DesignResult", "Disturbance", "G_PER_H_PER_KG_S", "PSD_SUFFIXES", "compare_files", "evaluate_design",
           "load_design", "overrides_from_dotted", "site_disturbance", "summary_lines", "unique_labels",
           "vc_disturbance", "write_files"]
