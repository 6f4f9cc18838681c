"""Benchmark: the streaming Welch cross-spectral matrix against pairwise scipy.signal.csd.

60 s of 8 channels at the paper's 24 kHz with the default [estimator.welch] settings. Prints the time
of the streaming estimator (one record, and 0.1 s blocks), of the n (n + 1) / 2 pairwise scipy ``csd``
calls that give the same matrix, their ratio, and the largest difference.

Run: ``python benchmarks/bench_estimator.py`` (named ``bench_*`` so it does not shadow the package).
"""

from __future__ import annotations

import time

import bench  # noqa: F401  (first: it sets OPENBLAS_NUM_THREADS=1 before numpy loads OpenBLAS, as the CLI does)
import numpy as np
from scipy import signal

from bench.config import build, load_config
from estimator.welch import WelchEstimator, WelchParams

FS_HZ = 24000.0
DURATION_S = 60.0
N_CHANNELS = 8
BLOCK = 2400  # 0.1 s blocks, as a streaming node would receive them


class Timer:
    """Wall-clock and process CPU time of a ``with`` block (CPU time is less affected by other load)."""

    def __enter__(self) -> Timer:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu

    def __str__(self) -> str:
        return f"{self.wall:.3f} s wall, {self.cpu:.3f} s CPU"


def main() -> None:
    params = build(WelchParams, load_config()["estimator"]["welch"], "estimator.welch")
    rng = np.random.default_rng(0)
    x = rng.standard_normal((N_CHANNELS, int(DURATION_S * FS_HZ)))
    names = tuple(f"ch{i}" for i in range(N_CHANNELS))

    est = WelchEstimator(params, FS_HZ, names)
    with Timer() as t_whole:
        est.process(x)
        g = est.result().g

    est = WelchEstimator(params, FS_HZ, names)
    with Timer() as t_blocks:
        for k in range(0, x.shape[1], BLOCK):
            est.process(x[:, k:k + BLOCK])
        est.result()

    kw = dict(fs=FS_HZ, window=params.window_samples(), nperseg=params.segment_length,
              noverlap=params.noverlap, nfft=params.nfft, detrend=False)
    worst = 0.0
    with Timer() as t_pairs:
        refs = {(i, j): signal.csd(x[i], x[j], **kw)[1] for i in range(N_CHANNELS) for j in range(i, N_CHANNELS)}
    for (i, j), ref in refs.items():
        worst = max(worst, float(np.max(np.abs(g[i, j] - ref)) / np.max(np.abs(ref))))

    print(f"{N_CHANNELS} channels x {DURATION_S:.0f} s at {FS_HZ:.0f} Hz, L = {params.segment_length}, "
          f"nfft = {params.nfft}, {est.n_averages} segments")
    print(f"streaming, one record       : {t_whole}")
    print(f"streaming, {BLOCK}-sample blocks: {t_blocks}")
    print(f"pairwise scipy csd ({N_CHANNELS * (N_CHANNELS + 1) // 2} calls): {t_pairs}")
    print(f"ratio pairwise / streaming (CPU): {t_pairs.cpu / t_whole.cpu:.1f}")
    print(f"max relative difference    : {worst:.2e}")


if __name__ == "__main__":
    main()
