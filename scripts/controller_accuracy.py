"""Control accuracy of the shaker controller (vibration_control) on the virtual platform, at 24 kHz.

Runs the closed loop (the controller against stewart's linear platform and its 24-bit DAQ with noise)
for a Table 2-like multi-sine on the fine line grid (1-550 Hz, spacing 1 / period) and prints what the
controller measured: per direction the RMS line error and the worst 1/6-octave band over 5-500 Hz, the
number of secant updates and the pre-test length. The target is flat in every direction, at the levels
of a Table 2 experiment ([experiments.table2]: a_z, a_y, a_x = a_y, rotations 5 /m x a_y).

    .venv/bin/python scripts/controller_accuracy.py --experiment 5 --period 19
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from stewart.accelerometers import AccelerometerArray, CasingReconstructor
from stewart.backends import make_platform
from stewart.geometry import jacobian
from stewart.params import PlatformParams
from vibration_control import (
    ControlSpec,
    Controller,
    ControllerParams,
    DirectionSpec,
    LineGrid,
    broadband_program,
    table2_program,
)

A_Z = (0.0078, 0.0091, 0.0174, 0.0527, 0.1684)
# [experiments.table2] a_y_rms_m_s2 as the Table 2 line-grid work sets it (a_y = 0.73 a_z at experiment 4)
A_Y = (0.000431, 0.0038597, 0.0121105, 0.038471, 0.1197555)


def flat_spec(rms: np.ndarray, f_low: float, f_high: float) -> ControlSpec:
    g = rms**2 / (f_high - f_low)
    dirs = [DirectionSpec(frequencies_hz=[f_low, f_high], levels=[v, v]) for v in g]
    return ControlSpec(*dirs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", type=int, default=5, help="Table 2 experiment 1..5 (levels)")
    ap.add_argument("--period", type=float, default=19.0, help="multi-sine period [s] (line spacing 1/period)")
    ap.add_argument("--fs", type=float, default=24000.0)
    ap.add_argument("--measured-periods", type=int, default=3)
    ap.add_argument("--broadband", action="store_true", help="the broadband run instead: 25-640 Hz, 2 s, 12 x (5 + 4)")
    ap.add_argument("--frequency", type=float, default=1.0, help="platform suspension-frequency factor")
    ap.add_argument("--mass", type=float, default=1.0, help="platform mass factor")
    ap.add_argument("--block", type=int, default=2400)
    ap.add_argument("--forgetting", type=float, default=None, help="override ControllerParams.forgetting")
    args = ap.parse_args()

    k = args.experiment - 1
    rms = np.array([A_Y[k], A_Y[k], A_Z[k], 5 * A_Y[k], 5 * A_Y[k], 5 * A_Y[k]])
    if args.broadband:
        grid = LineGrid.spanning(args.fs, 0.5, 25.0, 640.0)
        prog = broadband_program(flat_spec(rms, 25.0, 640.0), grid, 12, 5, 4, seed=3)
    else:
        grid = LineGrid.spanning(args.fs, 1.0 / args.period, 1.0, 550.0)
        prog = table2_program(flat_spec(rms, 1.0, 550.0), grid, args.measured_periods, seed=100 + k)
    p = PlatformParams()
    s = args.frequency**2 * args.mass
    p = dataclasses.replace(
        p, mass_kg=p.mass_kg * args.mass, inertia_kg_m2=(np.asarray(p.inertia_kg_m2) * args.mass).tolist(),
        legs=dataclasses.replace(p.legs, stiffness_n_m=(np.asarray(p.legs.stiffness_n_m) * s).tolist()))
    platform = make_platform(p, args.fs)
    daq = AccelerometerArray(p.accelerometer, args.fs)
    to_force = p.coil.gain_n_per_a * jacobian(p.legs).T
    params = ControllerParams() if args.forgetting is None else ControllerParams(forgetting=args.forgetting)
    ctl = Controller(prog, params, args.fs, CasingReconstructor(p).matrix)
    print(f"{'broadband' if args.broadband else f'table2 experiment {args.experiment}'}: {grid.bins.size} lines "
          f"{grid.f_hz[0]:.4g}-{grid.f_hz[-1]:.4g} Hz every {grid.df_hz:.4g} Hz (period {grid.period_s:g} s), "
          f"fs {args.fs:g} Hz, run {ctl.n_total / args.fs:.1f} s, schedule {ctl.schedule.as_dict()}")
    pending = np.zeros((6, 0))
    while True:
        d = ctl.drive_ready()
        pending = np.concatenate([pending, d], axis=1)
        if pending.shape[1] == 0:
            break
        take, pending = pending[:, :args.block], pending[:, args.block:]
        ctl.observe(daq.process(platform.process(to_force @ take).leg_acceleration).acceleration)
    acc = ctl.accuracy()
    print(f"pre-test {acc.pretest_s:g} s (median relative noise of H "
          f"{np.median(ctl.pretest_result.relative_noise):.2e}), secant updates {acc.iterations}, "
          f"measured periods {acc.measured_periods}, within tolerance: {acc.within_tolerance}")
    print(f"{'direction':>9} {'RMS line error [dB]':>20} {'of it noise [dB]':>17} {'worst 1/6-oct band [dB]':>24} "
          f"{'line SNR [dB]':>14}  band")
    for i, name in enumerate(acc.directions):
        print(f"{name:>9} {acc.rms_error_db[i]:>20.3f} {acc.noise_rms_db[i]:>17.3f} {acc.worst_band_db[i]:>+24.3f} "
              f"{acc.snr_db[i]:>14.1f}  {acc.worst_band[i]}")


if __name__ == "__main__":
    main()
