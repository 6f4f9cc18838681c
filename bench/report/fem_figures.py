"""Fig. 3 and Fig. 4 of the paper from the tube-window FEM: mode shapes and y-displacement along the tube."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.config import build  # noqa: E402
from bench.report.csv_columns import write_csv  # noqa: E402
from meter.fem import FemParams, build_fem, coriolis_distortion, node_displacements, reduced_modes, y_along_path  # noqa: E402

#: Flow of Fig. 4b's Coriolis distortion [kg/s]; the distortion is linear in it (1 g/h).
FIG4_FLOW_KG_S = 1e-3 / 3600.0
#: Number of modes drawn in Fig. 3 (the paper's first eight).
N_MODES = 8


def fig3_mode_shapes(cfg: Mapping[str, Any], out: Path) -> list[Path]:
    """Fig. 3: the first eight FEM mode shapes, drawn in 3-D (deformation exaggerated)."""
    system = build_fem(build(FemParams, cfg["fem"], "fem"))
    f, v, types = reduced_modes(system, N_MODES)
    nodes = system.nodes
    span = float(np.ptp(nodes, axis=0).max())
    fig = plt.figure(figsize=(14, 7))
    header, cols = ["node", "x_m", "y_m", "z_m"], [np.arange(len(nodes)), nodes[:, 0], nodes[:, 1], nodes[:, 2]]
    for k in range(N_MODES):
        d = node_displacements(system, v[:, k])
        scale = 0.25 * span / max(float(np.abs(d).max()), 1e-30)
        ax = fig.add_subplot(2, 4, k + 1, projection="3d")
        ax.plot(nodes[:, 0], nodes[:, 1], nodes[:, 2], color="0.7", lw=1)
        p = nodes + scale * d
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color="C0", lw=1.5)
        ax.set_title(f"({'abcdefgh'[k]}) mode {k + 1} - {f[k]:.1f} Hz\n{types[k]}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
        ax.view_init(elev=20, azim=-60)
        header += [f"mode{k + 1}_dx", f"mode{k + 1}_dy", f"mode{k + 1}_dz"]
        cols += [d[:, 0], d[:, 1], d[:, 2]]
    fig.suptitle("Fig. 3 - FEM mode shapes of the tube window (tube in the x-z plane, y out of plane)")
    png = out / "fig3_mode_shapes.png"
    fig.savefig(png, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return [png, write_csv(out / "fig3_mode_shapes.csv", header, cols)]


def fig4_along_path(cfg: Mapping[str, Any], out: Path) -> list[Path]:
    """Fig. 4: (a) y-displacement of modes 1-4 along the tube; (b) the Coriolis distortion of mode 3
    from the quadratic eigenproblem (Eq. 12) against Eq. 13's scaled modes."""
    system = build_fem(build(FemParams, cfg["fem"], "fem"))
    f, v, _ = reduced_modes(system, N_MODES)
    zeta, y = y_along_path(system, v[:, :4])
    dist = coriolis_distortion(system, FIG4_FLOW_KG_S, mode_index=2, n_modes=N_MODES)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for k in range(4):
        axes[0].plot(zeta, y[:, k], label=f"mode {k + 1} ({f[k]:.1f} Hz)")
    axes[0].set(xlabel="zeta (normalised tube length) [-]", ylabel="Gamma_y v_i [m per unit modal amplitude]",
                title="(a) y-displacement of the first four modes")
    axes[1].plot(dist.zeta, dist.y_distortion, "k", lw=2, label="Im v3, Eq. 12 (quadratic eigenproblem)")
    axes[1].plot(dist.zeta, dist.y_distortion_eq13, "--", color="C3", label="Eq. 13, all modes")
    for i in (0, 3):
        axes[1].plot(dist.zeta, dist.y_contributions[:, i], ":", label=f"alpha_{i + 1} Re(Gamma_y v_{i + 1})")
    axes[1].set(xlabel="zeta [-]", ylabel="flow-induced y-displacement [m per unit modal amplitude]",
                title=f"(b) Coriolis distortion of mode 3 at {dist.flow_kg_s * 3.6e6:g} g/h")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 4 - mode shapes along the tube (FEM)")
    png = out / "fig4_mode_shapes_along_tube.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    header = ["zeta"] + [f"y_mode{k + 1}" for k in range(4)] + ["y_distortion_eq12", "y_distortion_eq13",
                                                               "y_alpha1_mode1", "y_alpha4_mode4"]
    cols = [zeta] + [y[:, k] for k in range(4)] + [dist.y_distortion, dist.y_distortion_eq13,
                                                    dist.y_contributions[:, 0], dist.y_contributions[:, 3]]
    return [png, write_csv(out / "fig4_mode_shapes_along_tube.csv", header, cols)]
