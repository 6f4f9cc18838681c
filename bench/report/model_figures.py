"""``bench model figures``: PNG figures in the manner of the paper's Fig. 3, 4, 5, 6 and 11b, with CSV data.

Each figure is written as ``figN.png`` beside ``figN.csv`` (the numbers plotted, SI units, named columns).
Fig. 3 and 4 show mode shapes along the tube, which only the FEM has: they are drawn from the FEM
whichever model is selected, and say so in their title.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.config import build  # noqa: E402
from bench.report.csv_columns import write_csv  # noqa: E402,F401  (re-exported: lab_figures imports it from here)
from bench.runs.models import nominal_model  # noqa: E402
from estimator.rms_error import PhaseErrorParams  # noqa: E402
from estimator.transmissibility import (  # noqa: E402
    FrequencyGridParams,
    drive_frequency_hz,
    phase_transmissibility,
    transmissibility,
)
from meter.lowpass import LowPassParams  # noqa: E402
from meter.modal import CASING_AXES, ModalModel  # noqa: E402
from meter.origin_shift import OriginSweepParams, origin_sweep  # noqa: E402

#: The three dominant paths of Section 3.3: (output row, input column, label).
DOMINANT_PATHS = ((1, 1, "T y_cor, a_y"), (1, 3, "T y_cor, alpha_Rx"), (0, 5, "T y_act, alpha_Rz"))
OUTPUTS = ("y_act", "y_cor")


def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(x))


def fig5_transmissibility(model: ModalModel, f_hz: np.ndarray, out: Path) -> list[Path]:
    """Fig. 5: the 2x6 transmissibility of casing accelerations to y_act and y_cor (dominant three drawn)."""
    t = transmissibility(model, f_hz)
    fig, ax = plt.subplots(figsize=(8, 5))
    for row, col, label in DOMINANT_PATHS:
        ax.semilogx(f_hz, _db(t[row, col]), label=label)
    others = max(np.max(np.abs(t[r, c])) for r in range(2) for c in range(6)
                 if (r, c) not in {(p[0], p[1]) for p in DOMINANT_PATHS})
    ax.set(xlabel="frequency [Hz]", ylabel="|T| [dB re 1 m/(m/s^2) or m/(rad/s^2)]",
           title=f"Fig. 5 - transmissibility, {model.name} model (other nine paths: max |T| = {others:.1e})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    png = out / "fig5_transmissibility.png"
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    header = ["f_hz"] + [f"abs_T_{OUTPUTS[r]}_{CASING_AXES[c]}" for r in range(2) for c in range(6)]
    cols = [f_hz] + [np.abs(t[r, c]) for r in range(2) for c in range(6)]
    return [png, write_csv(out / "fig5_transmissibility.csv", header, cols)]


def fig6_phase_transmissibility(model: ModalModel, f_hz: np.ndarray, drive_amplitude_m: float,
                                lowpass: LowPassParams, fs_hz: float, out: Path) -> list[Path]:
    """Fig. 6: a_y -> phase difference without (2/A T_ycor) and with the demodulation band-pass (Eq. 28)."""
    without = phase_transmissibility(model, f_hz, drive_amplitude_m, None, fs_hz)[1]
    with_f = phase_transmissibility(model, f_hz, drive_amplitude_m, lowpass, fs_hz)[1]
    f3 = drive_frequency_hz(model)
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.semilogx(f_hz, _db(without), label="2/|y_act| T y_cor,a_y (no filter)")
    ax.semilogx(f_hz, _db(with_f), label=f"with band-pass F (2 x {lowpass.cutoff_hz:g} Hz around f3)")
    ax.axvline(f3, color="k", lw=0.5, ls=":")
    ax.set(xlabel="frequency [Hz]", ylabel="|T dphi,a_y| [dB re 1 rad/(m/s^2)]",
           title=(f"Fig. 6 - phase-difference transmissibility, {model.name} model, |y_act| = "
                  f"{drive_amplitude_m * 1e6:g} um, {lowpass.kind} order {lowpass.order}"))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    png = out / "fig6_phase_transmissibility.png"
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    csvp = write_csv(out / "fig6_phase_transmissibility.csv",
                     ["f_hz", "abs_T_dphi_a_y_unfiltered_rad_per_m_s2", "abs_T_dphi_a_y_filtered_rad_per_m_s2"],
                     [f_hz, np.abs(without), np.abs(with_f)])
    return [png, csvp]


def fig11b_origin_shift(models: list[ModalModel], params: OriginSweepParams, out: Path) -> list[Path]:
    """Fig. 11b: F_dis(1, alpha_Rx) against the height z/h of the point where the casing motion is imposed."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    header, cols = [], []
    for m in models:
        sweep = origin_sweep(m, params)
        ax.plot(sweep.z_over_h, sweep.f_dis, label=f"{m.name} (zero at z/h = {sweep.zero_crossing_over_h:.3f})")
        header += [f"{m.name}_z_over_h", f"{m.name}_z_m", f"{m.name}_F_dis_1_alpha_Rx"]
        cols += [sweep.z_over_h, sweep.z_m, sweep.f_dis]
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set(xlabel="origin height z/h [-]", ylabel="F_dis(1, alpha_Rx) [kg^0.5 m per rad/s^2]",
           title="Fig. 11b - influence of the origin height on the first Coriolis mode")
    ax.grid(True, alpha=0.3)
    ax.legend()
    png = out / "fig11b_origin_shift.png"
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return [png, write_csv(out / "fig11b_origin_shift.csv", header, cols)]


def write_model_figures(cfg: Mapping[str, Any], out_dir: Path, model_name: str | None = None) -> list[Path]:
    """Write all model figures for the selected model into ``out_dir``; return the files written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = nominal_model(cfg, model_name)
    f_hz = build(FrequencyGridParams, cfg["analysis"]["transmissibility"], "analysis.transmissibility").grid()
    phase = build(PhaseErrorParams, cfg["analysis"]["phase_error"], "analysis.phase_error")
    lowpass = build(LowPassParams, cfg["meter"]["lowpass"], "meter.lowpass")
    sweep = build(OriginSweepParams, cfg["analysis"]["origin_sweep"], "analysis.origin_sweep")
    written = fig5_transmissibility(model, f_hz, out_dir)
    written += fig6_phase_transmissibility(model, f_hz, phase.drive_amplitude_m, lowpass, phase.sample_rate_hz,
                                           out_dir)
    others = [nominal_model(cfg, name) for name in ("paper", "fem") if name != model.name and _available(cfg, name)]
    written += fig11b_origin_shift([model, *others], sweep, out_dir)
    written += _mode_shape_figures(cfg, out_dir)
    return written


def _available(cfg: Mapping[str, Any], name: str) -> bool:
    if name != "fem":
        return True
    if "fem" not in cfg:
        return False
    try:
        from meter.fem import fem_model  # noqa: F401
    except ImportError:
        return False
    return True


def _mode_shape_figures(cfg: Mapping[str, Any], out_dir: Path) -> list[Path]:
    """Fig. 3 and 4 from the FEM (the only model with a geometry)."""
    if not _available(cfg, "fem"):
        return []
    from bench.report.fem_figures import fig3_mode_shapes, fig4_along_path

    return fig3_mode_shapes(cfg, out_dir) + fig4_along_path(cfg, out_dir)
