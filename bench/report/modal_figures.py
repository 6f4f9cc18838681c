"""The stabilisation diagram of Table 1's identification (pLSCF poles per model order over the
measured FRF), with its CSV data."""

from __future__ import annotations

import csv as _csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.report.modal_id import ModalIdentification  # noqa: E402
from estimator.periodic_frf import PeriodicFrf  # noqa: E402

NAME = "stabilisation_diagram"


def stabilisation_diagram(ident: ModalIdentification, frf: PeriodicFrf, out: Path) -> list[Path]:
    """``stabilisation_diagram.png`` and ``.csv``: every order's physical poles (new, stable in frequency,
    in frequency and vector, selected) over the sum of |H| of all FRFs normalised by the input levels,
    with the identified modes marked."""
    d = ident.polymax.diagram
    lo, hi = ident.polymax.band_hz
    fig, ax = plt.subplots(figsize=(11, 6))
    rows = []
    styles = (("new", "o", "0.7", 10), ("stable f", "x", "tab:blue", 14), ("stable f+v", "s", "tab:orange", 12),
              ("selected", "s", "tab:green", 16))
    for k, p in enumerate(d.orders):
        f = d.f_hz[k]
        sf, sv, sel = d.stable_frequency[k], d.stable_vector[k], d.selected[k] >= 0
        cls = np.where(sel, 3, np.where(sf & sv, 2, np.where(sf, 1, 0)))
        for c, (_, marker, color, size) in enumerate(styles):
            m = cls == c
            if np.any(m):
                if marker == "x":
                    ax.scatter(f[m], np.full(m.sum(), p), marker=marker, s=size, color=color, linewidths=0.8)
                else:
                    ax.scatter(f[m], np.full(m.sum(), p), marker=marker, s=size, edgecolors=color,
                               facecolors="none" if c < 3 else color, linewidths=0.8)
        names = np.array([s[0] for s in styles])[cls]
        rows += [(p, fi, zi, name) for fi, zi, name in zip(f, d.zeta[k], names, strict=True)]
    # One legend entry per style, whatever the orders held.
    handles = [plt.Line2D([], [], marker=m, ls="", color=c, mfc="none" if i < 3 else c, label=label)
               for i, (label, m, c, _) in enumerate(styles)]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("model order")
    ax.set_xlim(lo, hi)
    band = (frf.f_hz >= lo) & (frf.f_hz <= hi)
    mag = np.sum(np.abs(frf.H[:, :, band]) * frf.u_rms[None, :, None], axis=(0, 1))
    ax2 = ax.twinx()
    ax2.semilogy(frf.f_hz[band], mag, color="k", lw=0.7)
    ax2.set_ylabel("sum |H| u_rms [m]")
    for m in ident.modes:
        if m.identified:
            ax.axvline(m.frequency_hz, color="tab:green", lw=0.6, alpha=0.6)
            ax.text(m.frequency_hz, max(d.orders) + 0.5, m.label.replace("mode ", ""), ha="center", fontsize=8)
    ax.set_title("Stabilisation diagram (pLSCF) of the broadband run's periodic FRF; lines: identified modes")
    fig.tight_layout()
    png = out / f"{NAME}.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    csv = out / f"{NAME}.csv"
    with csv.open("w", newline="") as fh:
        w = _csv.writer(fh)
        w.writerow(["order", "frequency_hz", "damping_ratio", "status"])
        w.writerows([r[0], f"{r[1]:.8g}", f"{r[2]:.6g}", r[3]] for r in rows)
    return [png, csv]
