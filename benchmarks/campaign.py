"""Benchmark of the default campaign in one process (``bench reproduce --in-process`` without the files).

Prints the campaign's wall time, the time per simulated second of each stage (excitation + platform,
meter, estimator) summed over the runs, the real-time factor (simulated time / wall time; goal >= 50x,
aim 100x), the peak memory, and the meter simulation against ``scipy.signal.lsim`` on the same state
space and input (goal >= 20x faster at <= 1e-6 relative difference), measured in this process.

Run: ``python benchmarks/campaign.py [--duration SECONDS]`` (default: the config's 60 s runs).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
from scipy import signal

from bench.config import load_config
from bench.lab.executor import InProcessExecutor
from bench.lab.reproduce import run_campaign
from bench.runs.setup import lab_setup
from meter.simulation import ModalSimulator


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None, help="seconds per run (default: config)")
    args = ap.parse_args()
    cfg = load_config()
    setup = lab_setup(cfg, args.duration)
    with InProcessExecutor(cfg) as ex:
        results, wall = run_campaign(setup, ex)
    simulated = sum(r.duration_s for r in results.values())
    stage = {k: sum(getattr(r.times, k) for r in results.values()) for k in ("excitation_platform", "meter",
                                                                              "estimator")}
    print(f"campaign: {len(results)} runs, {simulated:g} s simulated, wall {wall:.2f} s")
    for k, v in stage.items():
        print(f"  {k:20s} {1e3 * v / simulated:7.2f} ms per simulated second ({v:.2f} s)")
    other = wall - sum(stage.values())
    print(f"  {'setup + analysis':20s} {other:7.2f} s")
    print(f"real-time factor: {simulated / wall:.1f}x (goal >= 50x)")
    print(f"peak memory (max RSS): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    ratio, rel = lsim_ratio(setup)
    print(f"meter simulation vs scipy.signal.lsim (10 s, 7 inputs): {ratio:.1f}x faster, max rel. diff {rel:.1e}")


if __name__ == "__main__":
    main()
