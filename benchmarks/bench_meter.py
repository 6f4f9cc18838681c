"""Benchmark of the virtual meter: ModalSimulator against scipy.signal.lsim, and the whole instrument.

Run from the repository root as a module (run as a script, this file would shadow the ``meter``
package): ``python benchmarks/bench_meter.py [--seconds 60]``. Prints

* the time of :class:`meter.simulation.ModalSimulator` and of ``scipy.signal.lsim(..., interp=False)``
  (the same zero-order-hold system) on the same random inputs, their ratio and the maximum relative
  difference of the outputs;
* the time per simulated second of :class:`meter.instrument.MeterInstrument` (tube, sensors, drive,
  demodulator) for several block sizes.

Wall-clock and CPU times are both printed: on a shared machine the CPU time is the steadier one.
"""

from __future__ import annotations

import argparse
import time

import bench  # noqa: F401  (first: it sets OPENBLAS_NUM_THREADS=1 before numpy loads OpenBLAS, as the CLI does)
import numpy as np
from scipy import signal

from bench.config import build, load_config
from meter.as_built import AsBuiltParams, SensorNoiseParams, as_built_model
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams
from meter.instrument import MeterInstrument
from meter.lowpass import LowPassParams
from meter.paper_model import PaperModelParams, paper_model
from meter.simulation import ModalSimulator

FS_HZ = 24000.0
#: Flow of the benchmark: 10 paper flow units (10 g/h in the default reading of Eq. 11).
FLOW_UNITS = 10.0
#: A nominal sensitivity for the instrument run [rad s/kg] (its value does not affect the timing).
SENSITIVITY_RAD_S_PER_KG = -2668.0


class Timer:
    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated duration [s]")
    parser.add_argument("--skip-lsim", action="store_true", help="time the instrument only")
    args = parser.parse_args()

    cfg = load_config()
    nominal = paper_model(build(PaperModelParams, cfg["model"]["paper"], "model.paper"))
    model = as_built_model(nominal, build(AsBuiltParams, cfg["meter"]["as_built"], "meter.as_built"))
    flow = FLOW_UNITS * cfg["model"]["paper"]["flow_unit_kg_s"]
    n = int(round(args.seconds * FS_HZ))
    rng = np.random.default_rng(0)
    u = 0.1 * rng.standard_normal((7, n))
    u[0] = 1e-7 * rng.standard_normal(n)

    with Timer() as t_modal:
        y = ModalSimulator(model, FS_HZ, flow).process(u)
    print(f"ModalSimulator: {n} samples in {t_modal.wall:.3f} s wall, {t_modal.cpu:.3f} s CPU")
    if not args.skip_lsim:
        A, B, C, D = model.state_space(flow)
        t = np.arange(n) / FS_HZ
        with Timer() as t_lsim:
            _, y_ref, _ = signal.lsim((A, B, C, D), u.T, t, interp=False)
        rel = np.max(np.abs(y - y_ref.T)) / np.max(np.abs(y_ref))
        print(f"scipy lsim(interp=False): {t_lsim.wall:.3f} s wall, {t_lsim.cpu:.3f} s CPU")
        print(
            f"speed-up lsim/ModalSimulator: {t_lsim.wall / t_modal.wall:.1f} (wall), {t_lsim.cpu / t_modal.cpu:.1f} (CPU)"
        )
        print(f"max relative difference: {rel:.2e}")

    m = cfg["meter"]
    parts = dict(
        drive=build(DriveParams, m["drive"], "meter.drive"),
        lowpass=build(LowPassParams, m["lowpass"], "meter.lowpass"),
        demodulator=build(DemodulatorParams, m["demodulator"], "meter.demodulator"),
        sensors=build(SensorNoiseParams, m["sensors"], "meter.sensors"),
    )
    a0 = u[1:]
    for block in (240, 2400, 24000):
        inst = MeterInstrument(
            model, fs_hz=FS_HZ, sensitivity_rad_s_per_kg=SENSITIVITY_RAD_S_PER_KG, flow_kg_s=flow, **parts
        )
        with Timer() as t_inst:
            for k in range(0, n, block):
                inst.process(a0[:, k : k + block])
        print(
            f"MeterInstrument, blocks of {block:5d}: {t_inst.wall / args.seconds * 1e3:.1f} ms wall, "
            f"{t_inst.cpu / args.seconds * 1e3:.1f} ms CPU per simulated second "
            f"({args.seconds / t_inst.wall:.0f}x real time)"
        )


if __name__ == "__main__":
    main()
