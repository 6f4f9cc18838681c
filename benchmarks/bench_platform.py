"""Timing of the virtual Stewart platform per simulated second at 24 kHz, and the platform stage against
its floors in the same process.

Run: ``python benchmarks/bench_platform.py [seconds]`` (not ``platform.py``: that name shadows the
standard library's ``platform`` module, which numpy imports).

1. The campaign's platform stage (``bench.runs.stages.PlatformStage``: coil currents in, casing motion
   and the leg accelerometers' readings out, at the campaign's block size), timed in turn with the
   floors of ``benchmarks/floors.py``, ``repeats`` times: the issue's ``platform_floor`` (random forces,
   summed-input lfilter, accelerometer noise and quantisation) and ``platform_node_floor`` (the same
   without the random forces, which the shaker controller now synthesises: its time is the controller's
   stage, not the platform's). Prints the medians [ms per simulated s] and the median ratios, with the
   load average (other processes on the machine make every time longer, the ratios less so).
2. CPU seconds per simulated second of the multi-sine generator, the floor vibration, the linear
   platform (all 30 outputs), and the accelerometers plus reconstruction, at block sizes 240 and 2400,
   and the pymunk planar backend.
"""

from __future__ import annotations

import os
import sys
import time

import bench  # noqa: F401  (first: OpenBLAS single-threaded, as in the CLI)
import numpy as np

from bench.config import build, load_config
from bench.lab.reproduce import campaign_runs
from bench.runs.setup import lab_setup, make_platform_stage
from stewart.accelerometers import AccelerometerArray, CasingReconstructor
from stewart.excitation import ExcitationParams, FloorVibration, MultiSine
from stewart.linear import LinearPlatform
from stewart.params import PlatformParams
from stewart.planar import PymunkPlanarPlatform

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from floors import platform_floor, platform_node_floor  # noqa: E402

FS = 24000.0


def stage_against_floors(seconds: float = 4.0, repeats: int = 7) -> None:
    """Part 1 of the module docstring."""
    cfg = load_config()
    setup = lab_setup(cfg, max(seconds, 10.0))
    spec = campaign_runs(setup)[0]
    fs, bs = setup.fs_hz, setup.block_size
    n = int(seconds * fs)
    currents = 0.5 * np.random.default_rng(0).standard_normal((6, n))  # coil currents [A]
    blocks = [np.ascontiguousarray(currents[:, k:k + bs]) for k in range(0, n, bs)]

    def stage() -> float:
        st = make_platform_stage(setup, spec)
        t0 = time.perf_counter()
        for b in blocks:
            st.process(b)
        return (time.perf_counter() - t0) / seconds

    stage()  # warm-up
    t = {"stage": [], "floor": [], "node_floor": []}
    for _ in range(repeats):
        t["stage"].append(stage())
        t["floor"].append(platform_floor(setup, seconds=2, repeats=1))
        t["node_floor"].append(platform_node_floor(setup, seconds=2, repeats=1))
    st, fl, nf = (np.array(t[k]) for k in ("stage", "floor", "node_floor"))
    print(f"platform stage at block {bs}, {repeats} repeats of {seconds:g} s, load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs:")
    print(f"  stage {1e3 * np.median(st):6.2f} ms per simulated second")
    print(f"  floor {1e3 * np.median(fl):6.2f} ms (issue 10's, with the random forces): stage / floor "
          f"{np.median(st / fl):.2f}x (goal <= 1.3x)")
    print(f"  floor {1e3 * np.median(nf):6.2f} ms (the platform node's, without them): stage / floor "
          f"{np.median(st / nf):.2f}x")


def components(seconds: float = 10.0) -> None:
    """Part 2 of the module docstring."""
    cfg = load_config()
    p = build(PlatformParams, cfg["platform"], "platform")
    e = build(ExcitationParams, cfg["excitation"], "excitation")
    n = int(seconds * FS)
    for bs in (240, 2400):
        ms, floor = MultiSine(e.multisine, FS), FloorVibration(e.floor, FS)
        plat, acc, rec = LinearPlatform(p, FS), AccelerometerArray(p.accelerometer, FS), CasingReconstructor(p)
        t = dict.fromkeys(("multisine", "floor", "platform", "accelerometers"), 0.0)
        for _ in range(0, n, bs):
            t0 = time.process_time()
            f = ms.next(bs)
            t1 = time.process_time()
            a = floor.next(bs)
            t2 = time.process_time()
            blk = plat.process(f, a)
            t3 = time.process_time()
            rec.process(acc.process(blk.leg_acceleration).acceleration)
            t4 = time.process_time()
            for key, dt in zip(t, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                t[key] += dt
        per = {k: v / seconds for k, v in t.items()}
        print(f"block {bs:5d}: " + ", ".join(f"{k} {v:.4f}" for k, v in per.items()) + "  [CPU s per simulated s]")
    short = min(seconds, 1.0)
    m = int(short * FS)
    f = MultiSine(e.multisine, FS).next(m)
    f[[0, 4, 5]] = 0
    t0 = time.process_time()
    PymunkPlanarPlatform(p, FS).process(f)
    print(f"pymunk planar: {(time.process_time() - t0) / short:.3f} CPU s per simulated s ({short} s run)")


def main(seconds: float = 10.0) -> None:
    stage_against_floors()
    components(seconds)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
