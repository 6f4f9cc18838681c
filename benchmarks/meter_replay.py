"""Benchmark of the virtual meter alone, as a site replay uses it: casing accelerations in, Delta-phi out.

:class:`meter.instrument.MeterInstrument` (tube, sensors and their noise, drive loop, demodulator) on
``--seconds`` of random casing accelerations at the campaign's sample rate, in blocks of the campaign's
block size; prints its time per simulated second, its real-time factor, and its floor measured in the
same process just before and after (``benchmarks/floors.py``: the summed-input lfilter, mixing and low-pass, plus the sensors'
2 noise channels) with the ratio (goal <= 1.3x); beside it, for the reader, the floor with what the meter alone must also do
(``meter_alone_extras``: the six-axis casing projection and an arctan2 per output), and the first call of the compiled kernels in this process
(cache load, or compiling after an install).

Run: ``python benchmarks/meter_replay.py [--seconds 60]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import bench  # noqa: F401  (first: it sets OPENBLAS_NUM_THREADS=1 before numpy loads OpenBLAS, as the CLI does)
import numpy as np

from bench.config import load_config
from dsp_kernels import compiled
from bench.runs.setup import lab_setup
from meter.instrument import MeterInstrument

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from floors import draw_cost_ns, meter_alone_extras, meter_floor  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated duration [s]")
    args = ap.parse_args()
    setup = lab_setup(load_config())
    fs, block = setup.fs_hz, setup.block_size
    n = int(args.seconds * fs)
    a0 = 0.05 * np.random.default_rng(0).standard_normal((6, n))
    inst = MeterInstrument(setup.as_built, setup.drive, setup.lowpass, setup.demodulator, setup.sensors, fs,
                           setup.sensitivity_rad_s_per_kg, setup.flow_kg_s)
    inst.process(a0[:, :block])  # the kernels' first call (cache load or compile) is not timed
    floors = [(meter_floor(setup), meter_floor(setup, noise_channels=2), meter_alone_extras(setup))]
    t0 = time.perf_counter()
    for k in range(block, n, block):
        inst.process(a0[:, k:k + block])
    per_s = (time.perf_counter() - t0) / ((n - block) / fs)
    floors.append((meter_floor(setup), meter_floor(setup, noise_channels=2), meter_alone_extras(setup)))
    floor, noisy, extras = np.mean(floors, axis=0)  # before and after: the same drifting load as the run
    print(f"meter alone (casing accelerations in, Delta-phi out), {args.seconds:g} s in blocks of {block}: "
          f"{1e3 * per_s:.2f} ms per simulated second, {1 / per_s:.0f}x real time")
    print(f"  floor {1e3 * floor:.2f} ms (lfilter + mixing + low-pass): {per_s / floor:.2f}x; "
          f"with its sensors' noise draws {1e3 * noisy:.2f} ms: {per_s / noisy:.2f}x (goal <= 1.3x)")
    print(f"  beyond that floor, what the meter alone must also do (not in the goal's floor): the six casing "
          f"axes' projection and an arctan2 per output, {1e3 * extras:.2f} ms; with them "
          f"{1e3 * (noisy + extras):.2f} ms: {per_s / (noisy + extras):.2f}x")
    numpy_ns, bench_ns = draw_cost_ns()
    print(f"  a standard normal draw: numpy's (the floor's) {numpy_ns:.1f} ns, the instrument's NormalStream "
          f"{bench_ns:.1f} ns")
    print("  compiled kernels' first call in this process (not timed above): " + ", ".join(
        f"{k} {v:.3f} s" for k, v in compiled.first_call_s.items()))


if __name__ == "__main__":
    main()
