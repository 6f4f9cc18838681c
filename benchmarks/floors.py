"""The irreducible kernels of each campaign stage, timed with one library call each per simulated second.

Issue 10 defines a stage's *floor* as the time of the library calls no implementation of that stage can
avoid, on the stage's own data and sizes (sample rate, channel counts, model orders, filter orders of
the campaign's setup), one call per kernel per simulated second:

* estimator: Hann windowing of the segments completed in that second (8 channels, into the zero-padded
  FFT buffer), ``scipy.fft.rfft`` at nfft, and the 8 x 8 cross-products as one batched ``matmul``;
* meter: one ``lfilter`` with the as-built tube's whole denominator (8 modes: order 16) on one summed
  input, the demodulator's mixing (the four products of s1, s2 with 2 sin theta, 2 cos theta) and
  ``sosfilt`` of the four mixer channels with the low-pass sections; with ``noise_channels``, also
  the white-noise draws the stage cannot avoid (``standard_normal`` (noise_channels, n): the campaign's
  meter stage draws 8, the sensors' 2 and its casing accelerometers' 6, as the platform's floor counts
  its accelerometers' noise; the instrument alone draws its sensors' 2);
* excitation + platform: band-limited random forces (``standard_normal`` (6, n) through the band-pass
  ``sosfilt``), one ``lfilter`` with the platform's whole denominator on one summed input, the
  accelerometers' noise (``standard_normal`` (6, n)) and quantisation (``round`` and ``clip``);
  ``platform_node_floor`` (a variant, beside the issue's) leaves out the random forces: the campaign's
  drive now comes from the shaker controller, whose time the bench counts as the controller's stage, so
  this is the floor of the platform node alone (coil currents in, casing motion and readings out).

The floors draw their noise with numpy's ``Generator.standard_normal`` (the library call, as the issue
defines them); the stages draw from the bench's :class:`dsp_kernels.normal.NormalStream`, whose draws cost
less (:func:`draw_cost_ns` prints both).

Each floor is the median over ``repeats`` passes of ``seconds`` simulated seconds [s per simulated s].
Imported by ``benchmarks/campaign.py`` and ``benchmarks/meter_replay.py``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import fft, signal

from dsp_kernels.normal import NormalStream
from meter.lowpass import design_sos
from meter.simulation import ModalSimulator
from stewart.linear import state_space


def _median_per_second(kernel, seconds: int, repeats: int) -> float:
    kernel(0)  # warm-up (allocations, FFT plans)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for s in range(seconds):
            kernel(s)
        times.append((time.perf_counter() - t0) / seconds)
    return float(np.median(times))


def draw_cost_ns(n: int = 1_000_000, repeats: int = 3) -> tuple[float, float]:
    """Time per standard normal draw [ns]: numpy's ``Generator.standard_normal(out=)`` (PCG64), and the
    bench's :meth:`NormalStream.fill`, median of ``repeats`` fills of ``n``."""
    out = np.empty(n)
    rng, stream = np.random.default_rng(0), NormalStream(0)
    numpy_s = _median_per_second(lambda _s: rng.standard_normal(out=out), 1, repeats)
    bench_s = _median_per_second(lambda _s: stream.fill(out), 1, repeats)
    return 1e9 * numpy_s / n, 1e9 * bench_s / n


def _denominator(poles: np.ndarray) -> np.ndarray:
    """Real polynomial with the given poles and their conjugates (complex ones)."""
    p = np.concatenate([poles, np.conj(poles[np.abs(poles.imag) > 0])])
    return np.poly(p).real


def estimator_floor(setup, seconds: int = 8, repeats: int = 3) -> float:
    """Windowing + rfft + batched cross-product matmul, per simulated second [s]."""
    w = setup.welch
    fs, L, hop, nfft = setup.fs_hz, w.segment_length, w.hop, w.nfft
    n_ch = 8
    rng = np.random.default_rng(1)
    x = rng.standard_normal((n_ch, int(fs) + L))
    window = w.window_samples()
    per_second = max(1, int(round(fs / hop)))
    frames = np.lib.stride_tricks.sliding_window_view(x, L, axis=1)[:, ::hop][:, :per_second]
    work = np.zeros((n_ch, per_second, nfft))
    acc = np.zeros((nfft // 2 + 1, n_ch, n_ch), dtype=complex)

    def kernel(_s):
        np.multiply(frames, window, out=work[..., :L])
        spec = fft.rfft(work, axis=-1).transpose(2, 0, 1)  # (nf, n_ch, k)
        acc.__iadd__(np.matmul(spec.conj(), spec.transpose(0, 2, 1)))

    return _median_per_second(kernel, seconds, repeats)


def meter_floor(setup, seconds: int = 8, repeats: int = 3, noise_channels: int = 0) -> float:
    """Order-16 summed-input lfilter + mixing + four low-pass sosfilt (+ the noise draws), per simulated
    second [s]."""
    fs = setup.fs_hz
    n = int(fs)
    poles = np.exp(ModalSimulator(setup.as_built, fs, setup.flow_kg_s).eigenvalues / fs)
    a = _denominator(poles)
    b = np.zeros(a.size)
    b[1] = 1.0
    sos = design_sos(setup.lowpass, fs)
    rng = np.random.default_rng(2)
    u = 1e-12 * rng.standard_normal(n)
    s = 1e-6 * rng.standard_normal((2, 1, n))
    theta = 2 * np.pi * 150.0 / fs * np.arange(n)
    ref = 2.0 * np.stack([np.sin(theta), np.cos(theta)])[None]  # (1, 2, n)
    zi = np.zeros(a.size - 1)
    zs = np.zeros((sos.shape[0], 4, 2))
    mixed = np.empty((2, 2, n))

    def kernel(_s):
        nonlocal zi, zs
        _, zi = signal.lfilter(b, a, u, zi=zi)
        np.multiply(s, ref, out=mixed)
        _, zs = signal.sosfilt(sos, mixed.reshape(4, n), axis=-1, zi=zs)
        if noise_channels:
            rng.standard_normal((noise_channels, n))

    return _median_per_second(kernel, seconds, repeats)


def meter_alone_extras(setup, seconds: int = 8, repeats: int = 3) -> float:
    """What the meter alone must also do beyond :func:`meter_floor` (not part of the issue's floor) [s per s]:
    the casing's six accelerations into the modal inputs (one BLAS ``matmul`` (n, 6) x (6, 2m) into a
    reused array: the summed input of the floor's ``lfilter`` is given, a site replay has six axes) and
    Delta phi at every output sample (numpy's ``arctan2``, the library call; the instrument's own
    :func:`dsp_kernels.demodulation.phase_angle` costs less)."""
    fs = setup.fs_hz
    n = int(fs)
    casing = ModalSimulator(setup.as_built, fs, setup.flow_kg_s).kernel_arrays()[1]
    rng = np.random.default_rng(4)
    a0 = 0.05 * rng.standard_normal((6, n))
    w = np.empty((n, casing.shape[1]))
    phasor = 1e-12 * rng.standard_normal((2, n)) + np.array([[1e-10], [0.0]])  # near 0 rad, as Delta phi is
    n_out = len(range(0, n, setup.demodulator.output_decimation))
    delta_phi = np.empty(n_out)

    def kernel(_s):
        np.matmul(a0.T, casing, out=w)
        np.arctan2(phasor[1, :n_out], phasor[0, :n_out], out=delta_phi)

    return _median_per_second(kernel, seconds, repeats)


def platform_floor(setup, seconds: int = 8, repeats: int = 3, forces: bool = True) -> float:
    """Random forces + summed-input platform lfilter + accelerometer noise and quantisation [s per s]
    (without the random forces if not ``forces``)."""
    fs = setup.fs_hz
    n = int(fs)
    band = setup.excitation.random
    sos = signal.butter(band.order, [band.f_low_hz, band.f_high_hz], btype="bandpass", fs=fs, output="sos")
    A, *_ = state_space(setup.platform)
    a = _denominator(np.exp(np.linalg.eigvals(A)[np.linalg.eigvals(A).imag >= 0] / fs))
    b = np.zeros(a.size)
    b[1] = 1.0
    acc = setup.platform.accelerometer
    q = 2 * acc.range_v / 2**acc.bits
    top = 2 ** (acc.bits - 1)
    rng = np.random.default_rng(3)
    zs = np.zeros((sos.shape[0], 6, 2))
    zi = np.zeros(a.size - 1)

    u = None if forces else 1e-3 * rng.standard_normal(n)  # the summed input of forces from elsewhere

    def kernel(_s):
        nonlocal zs, zi
        if forces:
            f, zs = signal.sosfilt(sos, rng.standard_normal((6, n)), axis=-1, zi=zs)
            y, zi = signal.lfilter(b, a, f[0], zi=zi)
        else:
            y, zi = signal.lfilter(b, a, u, zi=zi)
        v = rng.standard_normal((6, n))
        np.clip(np.round(v / q), -top, top - 1)

    return _median_per_second(kernel, seconds, repeats)


def platform_node_floor(setup, seconds: int = 8, repeats: int = 3) -> float:
    """The platform node alone: summed-input platform lfilter + accelerometer noise and quantisation
    [s per s] (:func:`platform_floor` without the random forces)."""
    return platform_floor(setup, seconds, repeats, forces=False)
