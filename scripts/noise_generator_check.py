"""The meter's phase noise from its sensors' noise with the bench's generator against numpy's, over many seeds.

The signal path's noise comes from :class:`dsp_kernels.normal.NormalStream` (xoshiro256++ and the ziggurat)
instead of ``numpy.random.Generator`` (PCG64). Its draws are tested directly (``tests/dsp_kernels/
test_normal.py``); this checks what the bench measures from them: the RMS of the instrument's Delta phi
with the casing at rest (the Table 2 noise floor), for ``--seeds`` seeds of ``--seconds`` each, with each
generator feeding the same instrument. Prints each mean with its standard error and the difference in
standard errors.

Run: ``python scripts/noise_generator_check.py [--seeds 36] [--seconds 120]`` (about a minute).
"""

from __future__ import annotations

import argparse

import bench  # noqa: F401  (sets OPENBLAS_NUM_THREADS before numpy loads)
import numpy as np

from bench.config import load_config
from bench.runs.setup import lab_setup
from meter.instrument import MeterInstrument


class NumpyNormals:
    """numpy's generator behind the :class:`NormalStream` interface the sensor noise uses (``fill``)."""

    def __init__(self, seed) -> None:
        self._g = np.random.default_rng(seed)

    def fill(self, out: np.ndarray) -> None:
        self._g.standard_normal(out=out)


def phase_noise_rms(setup, seed: int, seconds: float, numpy_generator: bool) -> float:
    """RMS of the settled Delta phi [rad] with zero casing acceleration (its mean removed)."""
    inst = MeterInstrument(setup.as_built, setup.drive, setup.lowpass, setup.demodulator, setup.sensors,
                           setup.fs_hz, setup.sensitivity_rad_s_per_kg, setup.flow_kg_s, noise_seed=seed)
    if numpy_generator:
        inst._noise._rng = NumpyNormals([setup.sensors.seed, seed])  # the seed SensorNoise would use
    still = np.zeros((6, setup.block_size))
    parts = []
    for _ in range(int(seconds * setup.fs_hz / setup.block_size)):
        b = inst.process(still)
        parts.append(b.delta_phi[b.settled])
    d = np.concatenate(parts)
    return float(np.sqrt(np.mean((d - d.mean()) ** 2)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=36)
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per seed")
    args = ap.parse_args()
    setup = lab_setup(load_config())
    stats = {}
    for name, use_numpy in (("numpy PCG64", True), ("NormalStream", False)):
        r = np.array([phase_noise_rms(setup, s, args.seconds, use_numpy) for s in range(args.seeds)])
        stats[name] = (r.mean(), r.std(ddof=1) / np.sqrt(r.size), r.std(ddof=1) / r.mean())
        print(f"{name:13s}: Delta phi RMS {stats[name][0]:.5e} rad +- {stats[name][1]:.1e} (standard error; "
              f"one {args.seconds:g} s record scatters by {stats[name][2]:.1%})")
    (m1, e1, _), (m2, e2, _) = stats.values()
    print(f"difference {(m2 - m1) / m1:+.2%}, {(m2 - m1) / np.hypot(e1, e2):+.1f} standard errors")


if __name__ == "__main__":
    main()
