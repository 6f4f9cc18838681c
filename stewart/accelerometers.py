"""The six colocated accelerometers, the DAQ, and the reconstruction of a0 (Section 4.1, Eq. 30).

Each accelerometer sits at a leg's top joint, colocated with its voice coil, and measures the
acceleration along the leg axis (the platform's leg-axial acceleration ``PlatformBlock.leg_acceleration``).
The chain per channel: acceleration + white input-referred noise, times the sensitivity, clipped to the
DAQ range, quantised to ``bits`` (NI 4472: +-10 V, 24 bit). Reconstruction applies Eq. 30 (x'' = R q'')
and moves the result from P to the meter origin O, giving the measured a0 that the estimator uses.

The noise is drawn from one seeded :class:`~dsp_kernels.normal.NormalStream` as ``(n, 6)`` per block,
sample-major, so
the stream is the same for any split of the record into blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsp_kernels.daq import draw_quantise
from dsp_kernels.noise import add_white_noise
from dsp_kernels.normal import NormalStream
from stewart.geometry import sensor_to_cartesian, transport_matrix
from stewart.params import N_LEGS, AccelerometerParams, PlatformParams


@dataclass(frozen=True)
class AccelerometerBlock:
    """One block of DAQ readings, samples ``first_sample .. first_sample + n - 1``.

    Attributes
    ----------
    first_sample : int
    fs_hz : float
    volts : (6, n) array
        Quantised DAQ readings [V].
    acceleration : (6, n) array
        Readings in acceleration units, volts / sensitivity [m/s^2] (leg-axial, measured).
    n_clipped : int
        Number of readings in the block that hit the DAQ range.
    """

    first_sample: int
    fs_hz: float
    volts: np.ndarray
    acceleration: np.ndarray
    n_clipped: int


class AccelerometerArray:
    """Block processor: true leg-axial accelerations -> noisy, clipped, quantised DAQ readings.

    Parameters
    ----------
    params : AccelerometerParams
    fs_hz : float
        DAQ sample rate [Hz] (24 kHz in the paper); sets the noise variance of a white ASD.
    """

    def __init__(self, params: AccelerometerParams, fs_hz: float) -> None:
        if not (isinstance(fs_hz, int | float) and np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be a positive number, got {fs_hz!r}")
        self.params = params
        self.fs_hz = float(fs_hz)
        self.first_sample = 0
        self._rng = NormalStream(params.seed)
        self.process(np.zeros((N_LEGS, 0)))  # loads the compiled kernel now, not on the first block

    @property
    def quantum_v(self) -> float:
        """ADC step 2 range / 2^bits [V]."""
        return 2 * self.params.range_v / 2**self.params.bits

    @property
    def noise_rms_m_s2(self) -> float:
        """RMS of the white noise per sample, ASD * sqrt(fs / 2) [m/s^2]."""
        return self.params.noise_asd_m_s2_rthz * np.sqrt(self.fs_hz / 2)

    @property
    def generator(self) -> NormalStream:
        """The noise stream (replaced by :meth:`reset`): ``(n, 6)`` standard normal draws per block."""
        return self._rng

    def reset(self) -> None:
        """Back to sample 0 with the noise stream restarted from the seed."""
        self.first_sample = 0
        self._rng = NormalStream(self.params.seed)

    def process(self, leg_acc: np.ndarray) -> AccelerometerBlock:
        """Readings for the true leg-axial accelerations ``leg_acc`` (6, n) [m/s^2]."""
        a = np.asarray(leg_acc, dtype=float)
        if a.ndim != 2 or a.shape[0] != N_LEGS:
            raise ValueError(f"leg_acc must have shape (6, n), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("leg_acc contains NaN or inf")
        n = a.shape[1]
        p = self.params
        volts = np.empty((N_LEGS, n))
        acceleration = np.empty((N_LEGS, n))
        # Noise (drawn sample-major, (n, 6) per block: the same stream for any block split), sensitivity,
        # rounding to the ADC step and clipping in one compiled pass (numpy's
        # round(((a + noise) * sensitivity) / q) clipped, to the bit).
        n_clipped = draw_quantise(np.ascontiguousarray(a), self._rng, self.noise_rms_m_s2, p.sensitivity_v_per_m_s2,
                                  self.quantum_v, float(2 ** (p.bits - 1)), volts, acceleration)
        block = AccelerometerBlock(
            first_sample=self.first_sample,
            fs_hz=self.fs_hz,
            volts=volts,
            acceleration=acceleration,
            n_clipped=n_clipped,
        )
        self.first_sample += n
        return block


def cartesian_from_legs(params: PlatformParams, leg_acc: np.ndarray) -> np.ndarray:
    """Eq. 30 for accelerations: platform Cartesian acceleration at P, x'' = R q'' (6, n)."""
    return sensor_to_cartesian(params.legs) @ np.asarray(leg_acc, dtype=float)


def casing_from_cartesian(params: PlatformParams, cart_acc: np.ndarray) -> np.ndarray:
    """Cartesian acceleration at P moved to the meter origin O: a0 = T_O x'' (6, n), linearised."""
    return transport_matrix(params.meter_origin_m) @ np.asarray(cart_acc, dtype=float)


def casing_from_legs(params: PlatformParams, leg_acc: np.ndarray) -> np.ndarray:
    """The measured a0 at the meter origin from the six leg-axial accelerations: T_O R q'' (6, n)."""
    return (transport_matrix(params.meter_origin_m) @ sensor_to_cartesian(params.legs)) @ np.asarray(
        leg_acc, dtype=float
    )


class CasingReconstructor:
    """Block processor: DAQ readings in m/s^2 (6, n) -> measured a0 at the meter origin (6, n).

    The 6x6 matrix T_O R is computed once; stateless, so trivially block-size invariant.
    """

    def __init__(self, params: PlatformParams) -> None:
        self.matrix = transport_matrix(params.meter_origin_m) @ sensor_to_cartesian(params.legs)

    def process(self, leg_acc: np.ndarray) -> np.ndarray:
        a = np.asarray(leg_acc, dtype=float)
        if a.ndim != 2 or a.shape[0] != N_LEGS:
            raise ValueError(f"leg_acc must have shape (6, n), got {a.shape}")
        return self.matrix @ a


class CasingAccelerometers:
    """The meter casing's own accelerometers: physical a0 (6, n) plus white noise, ``process(a0) -> (6, n)``.

    The noise has the one-sided ASD ``asd`` [m/s^2/sqrt(Hz)] on the translational channels and the same
    number in rad/s^2/sqrt(Hz) on the rotational ones, i.e. a per-sample standard deviation of
    ``asd * sqrt(fs/2)``. It is drawn sample-major, ``(n, 6)`` per block, so any block split gives the same
    stream.

    Parameters
    ----------
    asd : float
        One-sided amplitude spectral density of the white noise [m/s^2/sqrt(Hz), rad/s^2/sqrt(Hz)].
    fs_hz : float
        Sample rate [Hz].
    seed : int or list of int
        Seed of the noise stream (:class:`~dsp_kernels.normal.NormalStream`, seeded as ``numpy.random.default_rng``).
    """

    def __init__(self, asd: float, fs_hz: float, seed: int | list[int]) -> None:
        self.rms = float(asd) * np.sqrt(fs_hz / 2)
        self._rng = NormalStream(seed)
        self.process(np.zeros((6, 0)))  # loads the compiled kernel now, not on the first block

    def process(self, a0: np.ndarray) -> np.ndarray:
        a = np.ascontiguousarray(a0, dtype=float)
        out = np.empty_like(a)
        # noise drawn (n, 6) sample-major and added in one compiled pass (the stream's draws, to the bit)
        add_white_noise(self._rng, self.rms, a, out)
        return out
