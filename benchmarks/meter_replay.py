"""Benchmark of the virtual meter alone, as a site replay uses it: casing accelerations in, Delta-phi out.

:class:`meter.instrument.MeterInstrument` (tube, sensors and their noise, drive loop, demodulator) on
``--seconds`` of random casing accelerations at the campaign's sample rate, in blocks of the campaign's
block size; prints its time per simulated second and its real-time factor, and its floor, measured in the
same process before every ``--stretch`` seconds of the run and weighted by them (``benchmarks/floors.py``:
the summed-input lfilter, mixing and low-pass, plus the sensors' 2 noise channels), with the ratio (goal
<= 1.3x). Beside it, for the reader, the floor with what the meter alone must also do
(``meter_alone_extras``: the six-axis casing projection and an arctan2 per output), and the first call of
the compiled kernels in this process (cache load, or compiling after an install).

Run: ``python benchmarks/meter_replay.py [--seconds 60] [--stretch 5]``.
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
    ap.add_argument("--stretch", type=float, default=5.0,
                    help="simulated seconds between two measurements of the floors [s]")
    args = ap.parse_args()
    setup = lab_setup(load_config())
    fs, block = setup.fs_hz, setup.block_size
    n = int(args.seconds * fs)
    stretch = max(1, round(args.stretch * fs / block)) * block
    a0 = 0.05 * np.random.default_rng(0).standard_normal((6, n))
    inst = MeterInstrument(setup.as_built, setup.drive, setup.lowpass, setup.demodulator, setup.sensors, fs,
                           setup.sensitivity_rad_s_per_kg, setup.flow_kg_s)
    inst.process(a0[:, :block])  # the kernels' first call (cache load or compile) is not timed
    # The floors are measured again before each stretch of the run and weighted by its duration: the run
    # and its floors then see the same (drifting) machine load, as campaign.py does per run.
    run_s, weighted = 0.0, np.zeros(3)
    k = block
    while k < n:
        floors = np.array([meter_floor(setup, seconds=1, repeats=1),
                           meter_floor(setup, seconds=1, repeats=1, noise_channels=2),
                           meter_alone_extras(setup, seconds=1, repeats=1)])
        stop = min(n, k + stretch)
        t0 = time.perf_counter()
        for j in range(k, stop, block):
            inst.process(a0[:, j:j + block])
        run_s += time.perf_counter() - t0
        weighted += floors * (stop - k)
        k = stop
    per_s = run_s / ((n - block) / fs)
    floor, noisy, extras = weighted / (n - block)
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
