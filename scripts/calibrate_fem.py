#!/usr/bin/env python
"""Calibrate the tube-window FEM's default geometry to Table 1's model column (and print the result).

    python scripts/calibrate_fem.py            # fit from the current [fem] defaults, print table + TOML values
    python scripts/calibrate_fem.py --check    # only print the table and checks for the current defaults

Nothing is written: copy the printed ``[fem.*]`` values into the defaults of ``meter/fem/params.py``, then
regenerate the shipped TOML with ``python -m bench.config --write-defaults``.

The fit (scipy.optimize.least_squares on log parameters) adjusts the loop's width, height, corner
radius, the gap between the two fixation stubs, the stub length, the sensor and actuator positions, the
lumped sensor and actuator masses and the six clamp springs; the tube cross-section and material stay
as configured. Residuals:

* log(f_i / f_Table1) of the eight modes, matched by type in the paper's order (k-th Coriolis mode of
  the FEM to the k-th Coriolis mode of Table 1, etc.);
* penalties if neighbouring modes come out in another order than Table 1's, or if a ninth-and-higher
  mode of a type drops below mode 8;
* weakly (weight ``SECONDARY_WEIGHT``), the moving mass and sensor scale that Eq. 19 and 26 imply:
  |F_dis(1, a_y)| = 0.00703 sqrt(kg), |y_cor(1)| = 154.47 and |y_act(3)| = 28.30 per unit modal
  amplitude (mass-normalised modes).

With ``--check`` (and after a fit) it also prints the mesh convergence (element length halved and
twice the elements per bend), the
assembly + eigen-solve time, C_red(1,3) per kg/s and per g/h, F_dis and the origin z that reproduces
Eq. 26's F_dis(1, alpha_Rx) / F_dis(1, a_y).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
import scipy.optimize

from bench.config import build, load_config
from meter import paper_data
from meter.fem import FemParams, build_fem, fem_model, reduced_modes

#: Weight of the secondary (mass and sensor-scale) residuals relative to the log-frequency ones.
SECONDARY_WEIGHT = 0.02
#: Weight and margin of the mode-order penalties (log frequency).
ORDER_WEIGHT, ORDER_MARGIN = 5.0, 0.01
#: Smallest half gap between the two fixation stubs [m] (the tube has to fit).
MIN_HALF_GAP_M = 5e-4
#: 1 g/h in kg/s.
G_PER_H_KG_S = 1e-3 / 3600.0

TARGET_HZ = paper_data.TABLE1_MODEL_HZ
TARGET_TYPES = paper_data.MODE_TYPES
PAPER_F_DIS_1_AY = abs(paper_data.F_DIS[0, 1])
PAPER_Y_COR_1 = abs(paper_data.Y_COR_ROW[0])
PAPER_Y_ACT_3 = abs(paper_data.Y_ACT_ROW[2])
PAPER_RX_OVER_AY = paper_data.F_DIS[0, 3] / paper_data.F_DIS[0, 1]

# Free parameters: (name, getter, setter). Every one is fitted as log(value).
CLAMP_KEYS = ("translation_x_n_m", "translation_y_n_m", "translation_z_n_m",
              "rotation_x_n_m_rad", "rotation_y_n_m_rad", "rotation_z_n_m_rad")


def _top_half(p: FemParams) -> float:
    return 0.5 * p.geometry.width_m - p.geometry.corner_radius_m


def pack(p: FemParams) -> np.ndarray:
    """The free parameters of ``p`` as the optimiser's vector (logs; positions as fractions of the top)."""
    g, m, c = p.geometry, p.masses, p.clamp
    half_gap = 0.5 * g.width_m - g.foot_length_m
    values = [g.width_m, g.height_m, g.corner_radius_m, half_gap - MIN_HALF_GAP_M, g.stub_length_m,
              g.sensor_x_m / _top_half(p), g.actuator_x_m / _top_half(p), m.sensor_kg, m.actuator_kg]
    values += [getattr(c, k) for k in CLAMP_KEYS]
    return np.log(np.asarray(values, float))


def unpack(x: np.ndarray, base: FemParams) -> FemParams:
    """Inverse of :func:`pack` on top of ``base`` (which supplies everything not fitted)."""
    v = np.exp(np.asarray(x, float))
    width, height, radius, gap, stub, xs, xa, ms, ma = v[:9]
    top = 0.5 * width - radius
    geometry = dataclasses.replace(
        base.geometry, width_m=width, height_m=height, corner_radius_m=radius,
        foot_length_m=0.5 * width - gap - MIN_HALF_GAP_M, stub_length_m=stub,
        sensor_x_m=xs * top, actuator_x_m=xa * top,
    )
    masses = dataclasses.replace(base.masses, sensor_kg=ms, actuator_kg=ma)
    clamp = dataclasses.replace(base.clamp, **dict(zip(CLAMP_KEYS, v[9:], strict=True)))
    return dataclasses.replace(base, geometry=geometry, masses=masses, clamp=clamp)


def match_modes(freqs: np.ndarray, types: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """FEM frequencies matched to Table 1 by type order, and the unmatched (extra) FEM frequencies."""
    out = np.full(TARGET_HZ.size, np.nan)
    used = np.zeros(freqs.size, bool)
    for kind in set(TARGET_TYPES):
        targets = [i for i, t in enumerate(TARGET_TYPES) if t == kind]
        fem = [i for i, t in enumerate(types) if t == kind]
        for a, b in zip(targets, fem, strict=False):
            out[a] = freqs[b]
            used[b] = True
    return out, freqs[~used]


def residuals(x: np.ndarray, base: FemParams) -> np.ndarray:
    n_res = 8 + 7 + 1 + 3
    try:
        p = unpack(x, base)
        system = build_fem(p)
        f, v, types = reduced_modes(system, 11)
    except ValueError:
        return np.full(n_res, 10.0)
    matched, extra = match_modes(f, types)
    r = np.log(matched / TARGET_HZ)
    r = np.where(np.isfinite(r), r, 3.0)
    order = [max(0.0, math.log(matched[k] / matched[k + 1]) + ORDER_MARGIN) * ORDER_WEIGHT
             if np.all(np.isfinite(matched[k:k + 2])) else 3.0 for k in range(7)]
    extra_pen = sum(max(0.0, math.log(TARGET_HZ[-1] * (1 + ORDER_MARGIN) / fe)) for fe in extra) * ORDER_WEIGHT
    v8 = v[:, :8]
    f_dis = v8.T @ system.M12
    y_cor = 0.5 * (system.gamma_s1 + system.gamma_s2) @ v8
    y_act = 0.5 * (system.gamma_s1 - system.gamma_s2) @ v8
    try:
        i_c, i_a = list(types).index("coriolis"), list(types).index("actuation")
        secondary = [math.log(abs(f_dis[i_c, 1]) / PAPER_F_DIS_1_AY), math.log(abs(y_cor[i_c]) / PAPER_Y_COR_1),
                     math.log(abs(y_act[i_a]) / PAPER_Y_ACT_3)]
    except (ValueError, IndexError):
        secondary = [3.0, 3.0, 3.0]
    return np.concatenate([r, order, [extra_pen], SECONDARY_WEIGHT * np.array(secondary)])


def report(p: FemParams) -> None:
    """Print the frequency table and the checks for parameters ``p``."""
    t0 = time.perf_counter()
    n_rep = 5
    for _ in range(n_rep):
        model = fem_model(p)
    elapsed = (time.perf_counter() - t0) / n_rep
    system = build_fem(p)
    f, types = model.frequencies_hz, model.mode_types
    err = f / TARGET_HZ - 1.0
    print(f"{'mode':>4} {'FEM f [Hz]':>11} {'Table 1 [Hz]':>12} {'error':>8}  {'FEM type':<10} {'paper type':<10}")
    for i in range(8):
        print(f"{i + 1:>4} {f[i]:>11.2f} {TARGET_HZ[i]:>12.1f} {100 * err[i]:>7.2f}%  {types[i]:<10} {TARGET_TYPES[i]:<10}")
    print(f"order and types match Table 1: {types == TARGET_TYPES}")
    print(f"rms error {100 * np.sqrt(np.mean(err**2)):.2f} %, largest {100 * np.max(np.abs(err)):.2f} %")
    fine = dataclasses.replace(p, mesh=dataclasses.replace(
        p.mesh, element_length_m=p.mesh.element_length_m / 2, min_arc_elements=2 * p.mesh.min_arc_elements))
    f_fine = fem_model(fine).frequencies_hz
    print(f"mesh: {system.n_nodes} nodes, {system.n_dofs} DOF; doubling the elements ({build_fem(fine).n_dofs} DOF)"
          f" moves the eight frequencies by at most {100 * np.max(np.abs(f / f_fine - 1.0)):.3f} %")
    print(f"fem_model (assembly + eigen-solve + reduction): {1e3 * elapsed:.1f} ms")
    tube_mass = system.mesh.length_m * p.tube.area_m2 * p.tube.density_kg_m3
    lumped = 2 * (p.masses.sensor_kg + p.masses.actuator_kg) + p.masses.middle_kg
    print(f"tube length {1e3 * system.mesh.length_m:.1f} mm, tube mass {1e3 * tube_mass:.4f} g, "
          f"lumped masses {1e3 * lumped:.4f} g")
    c13 = model.c_red_per_kg_s[0, 2]
    print(f"C_red(1,3) = {c13:.4g} per kg/s = {c13 * G_PER_H_KG_S:.4g} per g/h "
          f"(paper Eq. 11: {paper_data.C_RED_PER_UNIT_FLOW[0, 2]} per its unit)")
    print(f"F_dis(1,a_y) = {model.f_dis[0, 1]:.5f} sqrt(kg) (paper {paper_data.F_DIS[0, 1]}); "
          f"y_cor(1) = {model.y_cor_row[0]:.2f} (paper {paper_data.Y_COR_ROW[0]}); "
          f"y_act(3) = {model.y_act_row[2]:.2f} (paper {paper_data.Y_ACT_ROW[2]})")
    # F'(1,Rx) = F(1,Rx) + dz F(1,a_y) for an origin moved up by dz (ModalModel.shift_origin).
    dz = PAPER_RX_OVER_AY - model.f_dis[0, 3] / model.f_dis[0, 1]
    z_new = p.origin_m[2] + dz
    h = p.geometry.height_m - z_new
    z_zero = z_new - model.f_dis[0, 3] / model.f_dis[0, 1] - dz  # where F_dis(1,Rx) vanishes
    print(f"origin z reproducing Eq. 26's F_dis(1,Rx)/F_dis(1,a_y) = {PAPER_RX_OVER_AY:.5f} m: z = {z_new:.5f} m "
          f"(current {p.origin_m[2]:.5f}); F_dis(1,Rx) then vanishes {1e3 * (z_zero - z_new):.2f} mm above it, "
          f"z/h = {(z_zero - z_new) / h:.3f} with h = {1e3 * h:.2f} mm (paper Fig. 11b: ~0.4)")
    np.set_printoptions(precision=5, suppress=True, linewidth=130)
    print("F_dis (Eq. 26 layout, columns a_x a_y a_z alpha_Rx alpha_Ry alpha_Rz):")
    print(model.f_dis)
    print("C_red per g/h (Eq. 11 layout):")
    print(model.c_red_per_kg_s * G_PER_H_KG_S)
    print("y_act row:", model.y_act_row)
    print("y_cor row:", model.y_cor_row)


def print_toml(p: FemParams) -> None:
    g, m, c = p.geometry, p.masses, p.clamp
    print("\n# values for the defaults in meter/fem/params.py")
    print("[fem.geometry]")
    for k in ("width_m", "height_m", "corner_radius_m", "foot_length_m", "stub_length_m", "sensor_x_m",
              "actuator_x_m"):
        print(f"{k} = {getattr(g, k):.6g}")
    print("[fem.masses]")
    for k in ("sensor_kg", "actuator_kg", "middle_kg"):
        print(f"{k} = {getattr(m, k):.6g}")
    print("[fem.clamp]")
    for k in CLAMP_KEYS:
        print(f"{k} = {getattr(c, k):.6g}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    parser.add_argument("--check", action="store_true", help="only report on the current defaults")
    parser.add_argument("--max-nfev", type=int, default=60, help="least-squares function evaluations")
    args = parser.parse_args()
    base = build(FemParams, load_config()["fem"], "fem")
    print("== current defaults ==")
    report(base)
    if args.check:
        return
    x0 = pack(base)
    t0 = time.perf_counter()
    sol = scipy.optimize.least_squares(residuals, x0, args=(base,), diff_step=1e-4, max_nfev=args.max_nfev,
                                       x_scale=1.0)
    print(f"\n== fitted ({sol.nfev} evaluations, {time.perf_counter() - t0:.0f} s, cost {sol.cost:.3g}) ==")
    fitted = unpack(sol.x, base)
    report(fitted)
    print_toml(fitted)


if __name__ == "__main__":
    main()
