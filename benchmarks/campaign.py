"""Benchmark of the default campaign in one process (``bench reproduce --in-process`` without the files).

Prints the campaign's wall time, the time per simulated second of each node's work (controller,
platform, meter, estimator) summed over the runs, and of each stage of issue 10 (excitation + platform =
controller + platform: the drive comes from the shaker controller; meter; estimator), the real-time factor (simulated time / wall time; goal >= 50x,
aim 100x), the peak memory, and the meter simulation against ``scipy.signal.lsim`` on the same state
space and input (goal >= 20x faster at <= 1e-6 relative difference), measured in this process.

Then, in the same process, each stage's *floor* (``benchmarks/floors.py``: the kernels issue 10 names,
one library call each per simulated second, on the stage's own sizes) and the ratio stage / floor
(goal <= 1.3x), and the first-run cost of the compiled kernel (numba) in a fresh cache directory.

Run: ``python benchmarks/campaign.py [--duration SECONDS] [--block-size N] [--config FILE]`` (default: the
config's 60 s runs).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

import bench  # noqa: F401  (first: it sets OPENBLAS_NUM_THREADS=1 before numpy loads OpenBLAS, as the CLI does)
import numpy as np
from scipy import signal

from bench.config import load_config
from bench.lab.executor import InProcessExecutor
from bench.lab.reproduce import run_campaign
from bench.runs.setup import lab_setup
from meter.simulation import ModalSimulator

try:
    from dsp_kernels import compiled as kernels
except ImportError:  # a tree without the compiled kernels (to measure "before" with the same script)
    kernels = None

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from floors import draw_cost_ns, estimator_floor, meter_floor, platform_floor  # noqa: E402

STAGE_FLOORS = {"excitation_platform": platform_floor, "meter": meter_floor, "estimator": estimator_floor}


def lsim_ratio(setup, seconds: float = 10.0) -> tuple[float, float]:
    """Time ratio lsim / ModalSimulator and the max relative difference, on ``seconds`` of random input."""
    fs = setup.fs_hz
    n = int(seconds * fs)
    rng = np.random.default_rng(0)
    u = rng.standard_normal((7, n)) * np.array([1e-6, 0.05, 0.05, 0.05, 0.25, 0.25, 0.25])[:, None]
    sim = ModalSimulator(setup.as_built, fs)
    t0 = time.perf_counter()
    y = sim.process(u)
    t_sim = time.perf_counter() - t0
    a, b, c, d = setup.as_built.state_space()
    t = np.arange(n) / fs
    t0 = time.perf_counter()
    _, y_ref, _ = signal.lsim((a, b, c, d), u.T, t, interp=False)
    t_lsim = time.perf_counter() - t0
    rel = float(np.max(np.abs(y - y_ref.T)) / np.max(np.abs(y_ref)))
    return t_lsim / t_sim, rel


def first_run_cost() -> tuple[float, float]:
    """First calls of the compiled kernels in a fresh process: with an empty numba cache
    (compiling), and again with that cache filled (loading) [s]."""
    code = ("import time; import numpy as np; from dsp_kernels import modal as k, demodulation as d; t0 = time.perf_counter(); "
            "k.modal_recursion(np.full(2, 0.5 + 0j), np.zeros(2, complex), np.zeros((4, 8)), np.zeros((4, 8))); "
            "z = np.zeros; k.real_modal_sections(z(1), z(1), z(1), z((1, 3)), z((1, 3)), z((1, 3)), z((1, 2, 2)), "
            "z((1, 2, 2)), z((3, 8)), z((3, 8))); "
            "d.mix_lowpass(z((2, 8)), z(8), z(8), z((2, 6)), z((2, 4, 2)), z((4, 8))); d.phase_angle(z(8), z(8), z(8)); "
            "from dsp_kernels import instrument as m; m.meter_segment(z((8, 4)), 0, 0, 8, 0, 1.0, 0.0, 0.1, 1.0, "
            "z((8, 2)), z(2, complex), np.ones(4, np.uint64), 1.0, z((2, 6)), z((2, 4, 2)), z(5), z((2, 8)), "
            "z(8), z(8), z(8), z((2, 8))); "
            "m.modal_outputs(z((8, 4)), z((8, 2)), z(2, complex), z((2, 8))); "
            "m.meter_block(z((8, 4)), 0, 0, 0, 8, 1, 1.0, z(5), z(10), z(5), (0, z(0), 0.0, z(0), z(0)), z((8, 2)), "
            "z(2, complex), np.ones(4, np.uint64), 1.0, z((2, 6)), z((2, 4, 2)), z((2, 8)), z(8), z(8), z(8), z((2, 8)), "
            "z(5)); from dsp_kernels import drive_loop as dl; dl.period_end(np.array([0.0, 0, 1, 0, 1]), z(5), z(10), "
            "True); dl.startup_period(z(5), 8, 8, z(1), 0.0, 16); "
            "from dsp_kernels.normal import NormalStream; NormalStream(0).fill(z((8, 2))); "
            "print(time.perf_counter() - t0)")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = [float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                    check=True).stdout.split()[-1]) for _ in range(2)]
    return out[0], out[1]


def measure_floors(setup) -> dict[str, float]:
    """Each stage's floor now [s per simulated s] (the meter's also with its 8 noise channels' draws)."""
    out = {k: fn(setup, seconds=2, repeats=1) for k, fn in STAGE_FLOORS.items()}
    out["meter_noise"] = meter_floor(setup, seconds=2, repeats=1, noise_channels=8)
    return out


class FlooredExecutor:
    """The in-process executor, measuring every floor again just before each run: the floors and the
    stages then see the same (drifting) machine load, weighted by the runs' durations."""

    def __init__(self, ex, setup) -> None:
        self.ex, self.setup = ex, setup
        self.weighted = dict.fromkeys((*STAGE_FLOORS, "meter_noise"), 0.0)
        self.floor_wall = 0.0

    def __call__(self, setup, spec, progress=None):
        t0 = time.perf_counter()
        floors = measure_floors(self.setup)
        self.floor_wall += time.perf_counter() - t0
        result = self.ex(setup, spec, progress)
        for k, v in floors.items():
            self.weighted[k] += v * result.duration_s
        return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None, help="seconds per run (default: config)")
    ap.add_argument("--block-size", type=int, default=None, help="samples per block (default: config)")
    ap.add_argument("--config", default=None, help="a TOML file over the defaults (e.g. another campaign's shape)")
    args = ap.parse_args()
    cfg = load_config(args.config)
    setup = lab_setup(cfg, args.duration, args.block_size)
    cpu0 = time.process_time()
    with InProcessExecutor(cfg) as ex:
        floored = FlooredExecutor(ex, setup)
        results, wall = run_campaign(setup, floored)
    cpu = time.process_time() - cpu0 - floored.floor_wall  # the floors ran on an otherwise busy process
    wall -= floored.floor_wall
    simulated = sum(r.duration_s for r in results.values())
    parts = {k: sum(getattr(r.times, k) for r in results.values())
             for k in ("controller", "excitation_platform", "meter", "estimator")}
    print(f"campaign: {len(results)} runs, {simulated:g} s simulated, wall {wall:.2f} s (without the floor "
          f"measurements, {floored.floor_wall:.2f} s); this process had the CPU {cpu / wall:.0%} of that time")
    for k, v in parts.items():
        name = "platform" if k == "excitation_platform" else k
        print(f"  {name:20s} {1e3 * v / simulated:7.2f} ms per simulated second ({v:.2f} s)")
    # Issue 10's "excitation + platform" stage: the excitation (the drive) now comes from the shaker
    # controller, which also measures its feedback; both count, against the floor's random forces.
    stage = {"excitation_platform": parts["controller"] + parts["excitation_platform"], "meter": parts["meter"],
             "estimator": parts["estimator"]}
    other = wall - sum(stage.values())
    print(f"  {'setup + analysis':20s} {other:7.2f} s")
    print(f"real-time factor: {simulated / wall:.1f}x (goal >= 50x)")
    print(f"peak memory (max RSS): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print("stage floors (benchmarks/floors.py, measured before each run, weighted by the runs' durations); "
          "excitation_platform = controller + platform:")
    for k, v in stage.items():
        floor = floored.weighted[k] / simulated
        per_s = v / simulated
        print(f"  {k:20s} {1e3 * per_s:7.2f} ms, floor {1e3 * floor:6.2f} ms per simulated second: "
              f"{per_s / floor:5.2f}x its floor (goal <= 1.3x)")
        if k == "meter":
            noisy = floored.weighted["meter_noise"] / simulated
            print(f"  {'':20s} {'':10s} floor {1e3 * noisy:6.2f} ms with its 8 noise channels' draws: "
                  f"{per_s / noisy:5.2f}x")
    if kernels is not None:
        print("compiled kernels (numba), first call in this process: " + ", ".join(
            f"{k} {v:.3f} s" for k, v in kernels.first_call_s.items()))
        compile_s, load_s = first_run_cost()
        print(f"compiled kernels' first run in a fresh process: {compile_s:.2f} s with an empty cache "
              f"(compiling), {load_s:.3f} s with the cache filled")
    numpy_ns, bench_ns = draw_cost_ns()
    print(f"standard normal draws: numpy's Generator.standard_normal (PCG64; the floors' draws) {numpy_ns:.1f} ns, "
          f"the bench's NormalStream (xoshiro256++, the stages' draws) {bench_ns:.1f} ns per draw")
    ratio, rel = lsim_ratio(setup)
    print(f"meter simulation vs scipy.signal.lsim (10 s, 7 inputs): {ratio:.1f}x faster, max rel. diff {rel:.1e}")


if __name__ == "__main__":
    main()
