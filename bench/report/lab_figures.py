"""Figures of the virtual lab in the manner of the paper's Fig. 8, 9 and 10, each with its CSV data.

All measured curves come from the estimator's cross-spectra of the simulated signals; the model curves
are the nominal model's transmissibility (Eq. 25) and the Eq. 31-32 estimates built from measured PSDs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.runs.setup import RunResult  # noqa: E402
from bench.report.model_figures import write_csv  # noqa: E402
from estimator import frf  # noqa: E402
from estimator.transmissibility import transmissibility  # noqa: E402
from estimator.vibration_criteria import vc_acceleration_psd, vc_names  # noqa: E402
from meter.modal import CASING_AXES, ModalModel  # noqa: E402

#: Fig. 8's three measurements: (run name, input channel, output channel, model row, model column).
FIG8_PATHS = (
    ("single_y", "a_y", "y_cor", 1, 1),
    ("single_theta_x", "alpha_Rx", "y_cor", 1, 3),
    ("single_theta_z", "alpha_Rz", "y_act", 0, 5),
)
#: Frequency range of the lab figures [Hz] (the excitation's band).
F_RANGE_HZ = (1.0, 600.0)


def _band(f: np.ndarray) -> np.ndarray:
    return (f >= F_RANGE_HZ[0]) & (f <= F_RANGE_HZ[1])


def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(x))


def fig8_transmissibility(results: Mapping[str, RunResult], model: ModalModel, out: Path) -> list[Path]:
    """Fig. 8: measured (H1, single-direction runs) against modelled dominant transmissibilities."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    header, cols = [], []
    for ax, (run, x, y, row, col) in zip(axes, FIG8_PATHS, strict=True):
        if run not in results:
            continue
        cs = results[run].estimate.spectrum
        keep = _band(cs.f_hz)
        f = cs.f_hz[keep]
        h = frf.h1(cs, x, y)[keep]
        coh = frf.coherence(cs, x, y)[keep]
        t = transmissibility(model, f)[row, col]
        ax.semilogx(f, _db(h), label=f"measured H1 ({run})")
        ax.semilogx(f, _db(t), "--", label=f"{model.name} model")
        ax.set(ylabel="|T| [dB]", title=f"T {y},{x}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        header += [f"{run}_f_hz", f"{run}_abs_H1", f"{run}_coherence", f"{run}_abs_T_model"]
        cols += [f, np.abs(h), coh, np.abs(t)]
    axes[-1].set_xlabel("frequency [Hz]")
    fig.suptitle("Fig. 8 - transmissibility of casing vibrations to y_cor and y_act")
    png = out / "fig8_transmissibility_measured.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return [png, _csv_ragged(out / "fig8_transmissibility_measured.csv", header, cols)]


def _csv_ragged(path: Path, header: list[str], cols: list[np.ndarray]) -> Path:
    n = max((c.size for c in cols), default=0)
    padded = [np.concatenate([c, np.full(n - c.size, np.nan)]) for c in cols]
    return write_csv(path, header, padded)


def fig9_psd_estimates(broadband: RunResult, model: ModalModel, out: Path) -> list[Path]:
    """Fig. 9: measured PSDs of y_act and y_cor against the Eq. 31-32 estimates from measured a0 PSDs."""
    cs = broadband.estimate.spectrum
    keep = _band(cs.f_hz)
    f = cs.f_hz[keep]
    t = transmissibility(model, f)
    phi = {a: cs.psd(a)[keep] for a in CASING_AXES}
    est_act = np.abs(t[0, 5]) ** 2 * phi["alpha_Rz"]
    est_cor = np.abs(t[1, 1]) ** 2 * phi["a_y"] + np.abs(t[1, 3]) ** 2 * phi["alpha_Rx"]
    meas_act, meas_cor = cs.psd("y_act")[keep], cs.psd("y_cor")[keep]
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for ax, meas, est, name, eq in ((axes[0], meas_act, est_act, "y_act", "Eq. 31"),
                                    (axes[1], meas_cor, est_cor, "y_cor", "Eq. 32")):
        ax.loglog(f, meas, label=f"measured PSD {name}")
        ax.loglog(f, est, label=f"estimate ({eq}, {model.name} model, measured a0 PSD)")
        ax.set(ylabel="PSD [m^2/Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("frequency [Hz]")
    fig.suptitle(f"Fig. 9 - measured and estimated displacement PSDs ({broadband.spec.name} run)")
    png = out / "fig9_psd_estimates.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    csvp = write_csv(out / "fig9_psd_estimates.csv",
                     ["f_hz", "psd_y_act_measured_m2_hz", "psd_y_act_eq31_m2_hz", "psd_y_cor_measured_m2_hz",
                      "psd_y_cor_eq32_m2_hz"], [f, meas_act, est_act, meas_cor, est_cor])
    return [png, csvp]


def fig10_disturbance_psds(runs: Sequence[RunResult], out: Path) -> list[Path]:
    """Fig. 10: measured casing-acceleration PSDs of the Table 2 experiments with the VC curves."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    header, cols = [], []
    for run in runs:
        cs = run.estimate.spectrum
        keep = _band(cs.f_hz)
        f = cs.f_hz[keep]
        if not header:
            header.append("f_hz")
            cols.append(f)
        for k, axis in enumerate(CASING_AXES):
            psd = cs.psd(axis)[keep]
            ax = axes[0] if k < 3 else axes[1]
            ax.loglog(f, psd, lw=0.7, color=f"C{k % 3}", alpha=0.4 + 0.12 * (run.spec.experiment or 0),
                      label=f"{axis} exp. {run.spec.experiment}" if run is runs[-1] or run is runs[0] else None)
            header.append(f"exp{run.spec.experiment}_{axis}")
            cols.append(psd)
    f_vc = np.geomspace(1.0, F_RANGE_HZ[1], 400)
    for name in vc_names():
        if name.startswith("VC-"):
            axes[0].loglog(f_vc, vc_acceleration_psd(name, f_vc, extend=True), "k:", lw=0.6)
            axes[0].text(f_vc[-1], vc_acceleration_psd(name, f_vc[-1:], extend=True)[0], name, fontsize=6)
    axes[0].set(title="translations a_x, a_y, a_z [(m/s^2)^2/Hz], VC curves dotted", xlabel="frequency [Hz]")
    axes[1].set(title="rotations alpha_Rx, alpha_Ry, alpha_Rz [(rad/s^2)^2/Hz]", xlabel="frequency [Hz]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 10 - measured casing-acceleration PSDs of the Table 2 experiments")
    png = out / "fig10_disturbance_psds.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return [png, write_csv(out / "fig10_disturbance_psds.csv", header, cols)]
