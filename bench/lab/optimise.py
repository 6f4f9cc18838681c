"""``bench compare --optimise``: minimise a FEM design's RMS flow error at a site, then check it in time.

Parameters are dotted keys of ``[fem]`` with a range, e.g. ``geometry.height_m=0.012:0.02``. The base design
is the given config (default: the defaults) with ``[model] name = "fem"``; the objective is the RMS flow
error sigma_dphi / |S| (Eq. 29, Eq. 20) on one disturbance; the constraints and the optimiser's settings are
``[analysis.optimise]`` (:mod:`estimator.design_optimisation`). The base design is the reference of the
error reduction and a member of the initial population.

The optimum is then compared with the base design (:mod:`bench.report.compare`) and both are checked in
the time domain (:mod:`bench.lab.design_check`): each design's instrument under a synthetic casing
acceleration with the disturbance's PSD, measured RMS Delta-phi against Eq. 29.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from bench.compare_params import DesignCheckParams
from bench.config import ConfigError, build, load_config, merge
from bench.errors import BadInput
from bench.lab.design_check import DesignCheckResult, check_design
from bench.report.compare import (
    G_PER_H_PER_KG_S,
    DesignResult,
    Disturbance,
    comparison_json,
    evaluate_design,
    load_design,
    overrides_from_dotted,
    report_md,
    summary_lines,
    transmissibility_png,
)
from estimator.design_optimisation import (
    CONSTRAINT_NAMES,
    DesignPoint,
    OptimisationResult,
    OptimiseParams,
    optimise_design,
)
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from estimator.transmissibility import drive_mode_index
from meter.as_built import SensorNoiseParams
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams
from meter.fem import FemParams, fem_model
from meter.lowpass import LowPassParams


@dataclass(frozen=True)
class ParamRange:
    """One optimised parameter: its dotted key in ``[fem]`` and its bounds (SI, the key's unit)."""

    key: str
    low: float
    high: float


def parse_range(text: str) -> ParamRange:
    """``PARAM=LO:HI`` -> ParamRange; BadInput naming what is wrong."""
    name, sep, rng = text.partition("=")
    lo_text, sep2, hi_text = rng.partition(":")
    if not sep or not sep2 or not name.strip():
        raise BadInput(f"--optimise {text!r}: expected PARAM=LO:HI, e.g. geometry.height_m=0.012:0.02")
    key = name.strip().removeprefix("fem.")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        raise BadInput(f"--optimise {text!r}: LO and HI must be numbers") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise BadInput(f"--optimise {text!r}: need finite LO < HI")
    return ParamRange(key, lo, hi)


def check_ranges(ranges: Sequence[ParamRange], fem_tree: Mapping[str, Any]) -> None:
    """Every key names a real-valued leaf of ``[fem]``, at most once."""
    keys = [r.key for r in ranges]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise BadInput(f"--optimise: parameter(s) given twice: {', '.join(dup)}")
    for r in ranges:
        node: Any = fem_tree
        for part in r.key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise BadInput(f"--optimise {r.key!r}: no such [fem] parameter (see `bench config show`, e.g. "
                               "geometry.height_m, geometry.width_m, tube.outer_diameter_m)")
            node = node[part]
        if isinstance(node, bool) or not isinstance(node, float):
            raise BadInput(f"--optimise {r.key!r}: not a real-valued [fem] parameter (got {node!r})")


@dataclass(frozen=True)
class OptimiseOutcome:
    """The optimisation, the two designs compared, and their time-domain checks."""

    ranges: tuple[ParamRange, ...]
    disturbance: Disturbance
    result: OptimisationResult
    compared: tuple[DesignResult, DesignResult]
    checks: tuple[DesignCheckResult, DesignCheckResult]
    optimum_overrides: dict[str, Any]


def run_optimisation(base_config: Path | None, ranges: Sequence[ParamRange], disturbance: Disturbance) -> OptimiseOutcome:
    """Optimise, compare and check (see module docstring)."""
    if disturbance.phi.ndim != 2:
        raise BadInput("--optimise: the time-domain check takes independent directions (a (6, nf) PSD)")
    base_cfg = load_config(base_config, {"model": {"name": "fem"}})
    check_ranges(ranges, base_cfg["fem"])
    opt = build(OptimiseParams, base_cfg["analysis"]["optimise"], "analysis.optimise")
    phase = build(PhaseErrorParams, base_cfg["analysis"]["phase_error"], "analysis.phase_error")
    lowpass = build(LowPassParams, base_cfg["meter"]["lowpass"], "meter.lowpass")
    keys = [r.key for r in ranges]

    def evaluate(x: np.ndarray) -> DesignPoint:
        cfg = merge(base_cfg, overrides_from_dotted(dict(zip(keys, x, strict=True))))
        model = fem_model(build(FemParams, cfg["fem"], "fem"))  # ConfigError / ValueError: not buildable
        res = rms_phase_error(model, disturbance.f_hz, disturbance.phi, phase, lowpass)
        return DesignPoint(res.flow_error_kg_s, res.f3_hz, res.sensitivity_rad_s_per_kg,
                           model.frequencies_hz, drive_mode_index(model))

    x0 = np.array([_leaf(base_cfg["fem"], k) for k in keys])
    result = optimise_design(evaluate, keys, [(r.low, r.high) for r in ranges], opt, x0=x0)
    if result.reference is None:
        raise ConfigError("the base design's FEM cannot be built or has no drive mode")
    over = {"model": {"name": "fem"}, **overrides_from_dotted(dict(zip(keys, result.x.tolist(), strict=True)))}
    base = load_design(base_config, {"model": {"name": "fem"}}, label="base")
    optimum = load_design(base_config, over, label="optimum")
    # No as-built column here: [meter.as_built] describes one built meter (Table 1's experiment
    # frequencies), not a new geometry.
    compared = (evaluate_design(base, [disturbance], as_built=False),
                evaluate_design(optimum, [disturbance], as_built=False))
    check = build(DesignCheckParams, base_cfg["analysis"]["design_check"], "analysis.design_check")
    meter = base_cfg["meter"]
    args = (check, phase, lowpass, build(DriveParams, meter["drive"], "meter.drive"),
            build(DemodulatorParams, meter["demodulator"], "meter.demodulator"),
            build(SensorNoiseParams, meter["sensors"], "meter.sensors"))
    try:
        checks = tuple(check_design(d.model, disturbance.f_hz, disturbance.phi, *args) for d in (base, optimum))
    except ValueError as exc:
        raise BadInput(f"time-domain check: {exc}") from None
    return OptimiseOutcome(tuple(ranges), disturbance, result, compared, checks, over)  # type: ignore[arg-type]


def _leaf(tree: Mapping[str, Any], key: str) -> float:
    node: Any = tree
    for part in key.split("."):
        node = node[part]
    return float(node)


# ------------------------------------------------------------------------------------------- output
def _check_json(c: DesignCheckResult) -> dict[str, Any]:
    return {"measured_rms_delta_phi_rad": c.measured_sigma_rad, "measured_mean_delta_phi_rad": c.measured_mean_rad,
            "predicted_rms_delta_phi_rad": c.predicted_sigma_rad,
            "predicted_on_realised_psd_rad": c.predicted_realised_sigma_rad, "measured_over_predicted": c.ratio,
            "duration_s": c.duration_s, "drive_frequency_hz": c.drive_frequency_hz, "drive_locked": c.locked}


def outcome_json(o: OptimiseOutcome) -> dict[str, Any]:
    r = o.result
    ref = r.reference
    assert ref is not None
    base_check, opt_check = o.checks
    return {
        "disturbance": o.disturbance.name,
        "parameters": [{"key": f"fem.{p.key}", "low": p.low, "high": p.high, "base": float(x0), "optimum": float(x)}
                       for p, x0, x in zip(o.ranges, r.reference_x, r.x, strict=True)],
        "base": {"rms_flow_error_g_per_h": ref.flow_error_kg_s * G_PER_H_PER_KG_S, "drive_frequency_hz": ref.f3_hz,
                 "sensitivity_rad_s_per_kg": ref.sensitivity_rad_s_per_kg, "constraint_slacks": r.reference_slacks},
        "optimum": {"rms_flow_error_g_per_h": r.point.flow_error_kg_s * G_PER_H_PER_KG_S,
                    "drive_frequency_hz": r.point.f3_hz, "sensitivity_rad_s_per_kg": r.point.sensitivity_rad_s_per_kg,
                    "constraint_slacks": r.slacks, "constraints_hold": r.feasible, "active_constraints": list(r.active)},
        "error_reduction": r.error_reduction,
        "evaluations": r.evaluations,
        "optimiser_message": r.message,
        "time_domain_check": {
            "base": _check_json(base_check), "optimum": _check_json(opt_check),
            "measured_error_reduction": 1.0 - (opt_check.measured_sigma_rad / abs(r.point.sensitivity_rad_s_per_kg))
            / (base_check.measured_sigma_rad / abs(ref.sensitivity_rad_s_per_kg)),
        },
        "comparison": comparison_json(o.compared),
    }


def outcome_lines(o: OptimiseOutcome, opt: OptimiseParams | None = None) -> list[str]:
    """What the command prints."""
    r = o.result
    ref = r.reference
    assert ref is not None
    lines = [f"optimised on {o.disturbance.name}: {r.evaluations} designs evaluated ({r.message})"]
    lines.append(f"{'parameter':<28} {'low':>10} {'high':>10} {'base':>10} {'optimum':>10}")
    for p, x0, x in zip(o.ranges, r.reference_x, r.x, strict=True):
        lines.append(f"{'fem.' + p.key:<28} {p.low:>10.5g} {p.high:>10.5g} {x0:>10.5g} {x:>10.5g}")
    lines.append(f"RMS flow error: base {ref.flow_error_kg_s * G_PER_H_PER_KG_S:.3f} g/h -> optimum "
                 f"{r.point.flow_error_kg_s * G_PER_H_PER_KG_S:.3f} g/h (reduction {r.error_reduction:.1%})")
    lines.append(f"optimum: f3 = {r.point.f3_hz:.2f} Hz, S = {r.point.sensitivity_rad_s_per_kg:.2f} rad s/kg; "
                 f"constraints hold: {'yes' if r.feasible else 'NO'}; active: {', '.join(r.active) or 'none'}")
    lines.append("constraint slacks (>= 0 holds): " + ", ".join(f"{k} {r.slacks[k]:.4g}" for k in CONSTRAINT_NAMES))
    for label, c in zip(("base", "optimum"), o.checks, strict=True):
        lines.append(f"time-domain check {label}: measured RMS dphi {c.measured_sigma_rad:.4e} rad over "
                     f"{c.duration_s:.0f} s, Eq. 29 {c.predicted_sigma_rad:.4e} rad (ratio {c.ratio:.3f}; "
                     f"drive {'locked' if c.locked else 'NOT locked'} at {c.drive_frequency_hz:.2f} Hz)")
    meas = outcome_json(o)["time_domain_check"]["measured_error_reduction"]
    lines.append(f"measured flow-error reduction (time domain, each design's own S): {meas:.1%}")
    lines.append("")
    lines += summary_lines(o.compared)
    return lines


def outcome_md(o: OptimiseOutcome) -> str:
    j = outcome_json(o)
    r = o.result
    out = ["# Design optimisation", "",
           f"Minimised: the RMS flow error (Eq. 29 / |S|) on {o.disturbance.name}, over the FEM parameters below, "
           "with scipy.optimize.differential_evolution under the constraints of `[analysis.optimise]`.", "",
           "| parameter | low | high | base | optimum |", "|---|---:|---:|---:|---:|"]
    for p in j["parameters"]:
        out.append(f"| {p['key']} | {p['low']:.5g} | {p['high']:.5g} | {p['base']:.5g} | {p['optimum']:.5g} |")
    out += ["", f"- flow error: base {j['base']['rms_flow_error_g_per_h']:.3f} g/h, optimum "
            f"{j['optimum']['rms_flow_error_g_per_h']:.3f} g/h: **reduction {r.error_reduction:.1%}**",
            f"- constraints hold at the optimum: {'yes' if r.feasible else 'no'}; active: "
            f"{', '.join(r.active) or 'none'}",
            "- slacks at the optimum (>= 0 holds): " + ", ".join(f"{k} = {v:.4g}" for k, v in r.slacks.items()),
            f"- {r.evaluations} designs evaluated; optimiser: {r.message}", "",
            "## Time-domain check", "",
            "Each design's virtual instrument (meter alone: tube, drive loop, demodulator; no as-built deviations; "
            "`[analysis.design_check]`) under a synthetic casing acceleration shaped to the disturbance's PSD.", "",
            "| design | measured RMS dphi [rad] | Eq. 29 [rad] | Eq. 29 on the realised PSD [rad] | measured / "
            "Eq. 29 |", "|---|---:|---:|---:|---:|"]
    for label, c in zip(("base", "optimum"), o.checks, strict=True):
        out.append(f"| {label} | {c.measured_sigma_rad:.4e} | {c.predicted_sigma_rad:.4e} | "
                   f"{c.predicted_realised_sigma_rad:.4e} | {c.ratio:.3f} |")
    out += ["", f"Measured flow-error reduction: {j['time_domain_check']['measured_error_reduction']:.1%}.", "",
            "The optimum as a config (on top of the base config): `optimum.toml`.", "", "---", ""]
    out.append(report_md(o.compared, title="Base and optimum side by side"))
    return "\n".join(out)


def outcome_files(o: OptimiseOutcome) -> dict[str, str | bytes]:
    return {
        "optimise.json": json.dumps(outcome_json(o), indent=2) + "\n",
        "report.md": outcome_md(o) + "\n",
        "optimum.toml": "# bench compare --optimise: the optimum, on top of the base config\n"
                        + tomli_w.dumps(o.optimum_overrides),
        "transmissibility.png": transmissibility_png(o.compared),
    }
