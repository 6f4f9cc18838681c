"""Phase demodulation of the two sensor signals (Section 3.2.1, Eq. 20-24).

Each sensor signal is mixed with the sine and cosine of the drive's reference phase theta[k] (the PLL
waveforms) and low-pass filtered (:func:`meter.lowpass.design_sos`), which leaves two DC values per
sensor (Eq. 21-22): LPF(2 s_i sin theta) = A_i cos phi_i and LPF(2 s_i cos theta) = A_i sin phi_i. The
phase follows from ``arctan2`` (Eq. 23), the phase difference from Eq. 24 with Eq. 14's +pi (the two
sensors sit on either side of the twist axis, 180 degrees apart at zero flow):

    Delta phi = phi_1 - phi_2 + pi   wrapped to [-pi, pi),

and the mass flow from Eq. 20, mdot = Delta phi / S. The four mixer channels are filtered with
carried filter states (the compiled kernel :func:`dsp_kernels.demodulation.mix_lowpass`: the mixing and
``sosfilt``'s recursion in one pass), so any block split gives the same result. The output can be
decimated by an integer factor; kept samples are those whose absolute index is a multiple of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dsp_kernels.demodulation import mix_lowpass, phase_angle
from meter.lowpass import LowPassParams, design_sos
from paramdoc import documented, param


def wrapped_difference(phi1: np.ndarray, phi2: np.ndarray) -> np.ndarray:
    """Delta phi = mod(phi1 - phi2, 2 pi) - pi [rad] for phases in [-pi, pi] (Eq. 14, 24), element by element.

    Equal to ``np.mod(phi1 - phi2, 2 * np.pi) - np.pi`` to the bit (numpy's mod is fmod, then + 2 pi where the
    remainder is negative, and fmod leaves |d| < 2 pi as it is), at a fraction of its cost.
    """
    d = phi1 - phi2
    full_turn = d == 2 * np.pi if d.size and d.max() >= 2 * np.pi else None  # phi1 = pi, phi2 = -pi: fmod gives 0
    d += (d < 0.0) * (2 * np.pi)
    if full_turn is not None:
        d[full_turn] = 0.0
    d -= np.pi
    return d


@documented
@dataclass(frozen=True)
class DemodulatorParams:
    """Phase demodulator output (config ``[meter.demodulator]``); the low-pass filter is ``[meter.lowpass]``."""

    output_decimation: int = param(
        1, "-", "Keep every this-th Delta-phi sample (absolute sample index a multiple of it); 1 keeps all."
    )
    def __post_init__(self) -> None:
        d = self.output_decimation
        if not (isinstance(d, int) and not isinstance(d, bool) and d >= 1):
            raise ValueError(f"output_decimation must be an integer >= 1, got {d!r}")


@dataclass(frozen=True)
class DemodulatorBlock:
    """Demodulator output for one block.

    Attributes
    ----------
    index : (m,) int array
        Absolute sample indices of the outputs.
    phi1, phi2 : (m,) arrays
        Sensor phases relative to sin(theta) [rad] (Eq. 23).
    delta_phi : (m,) array
        Phase difference Delta phi [rad] (Eq. 14, 24).
    flow : (m,) array
        Mass flow Delta phi / S [kg/s] (Eq. 20).
    """

    index: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    delta_phi: np.ndarray
    flow: np.ndarray


class PhaseDemodulator:
    """Dual quadrature demodulator (Eq. 21-24) with the flow from Eq. 20.

    Parameters
    ----------
    lowpass : LowPassParams
        The low-pass filter (config ``[meter.lowpass]``).
    params : DemodulatorParams
    fs_hz : float
        Sample rate [Hz].
    sensitivity_rad_s_per_kg : float
        Measurement sensitivity S = Delta phi / mdot [rad s/kg] (Eq. 20), non-zero.
    """

    def __init__(
        self, lowpass: LowPassParams, params: DemodulatorParams, fs_hz: float, sensitivity_rad_s_per_kg: float
    ):
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz}")
        s = float(sensitivity_rad_s_per_kg)
        if not (np.isfinite(s) and s != 0):
            raise ValueError(
                f"sensitivity_rad_s_per_kg must be finite and non-zero, got {sensitivity_rad_s_per_kg}"
            )
        self.lowpass = lowpass
        self.params = params
        self.fs_hz = float(fs_hz)
        self.sensitivity_rad_s_per_kg = s
        self._sos = np.ascontiguousarray(design_sos(lowpass, fs_hz), dtype=float)
        self._zi = np.zeros((self._sos.shape[0], 4, 2))
        self._sample = 0

    @property
    def sample_index(self) -> int:
        """Absolute index of the next input sample."""
        return self._sample

    def process(self, s1, s2, theta) -> DemodulatorBlock:
        """Demodulate one block.

        Parameters
        ----------
        s1, s2 : (n,) arrays
            Sensor signals [m].
        theta : (n,) array
            Reference phase of the PLL waveforms [rad].
        """
        arrays = []
        for name, value in (("s1", s1), ("s2", s2), ("theta", theta)):
            arr = np.asarray(value, dtype=float)
            if arr.ndim != 1:
                raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or inf")
            arrays.append(arr)
        s1, s2, theta = arrays
        n = s1.size
        if s2.size != n or theta.size != n:
            raise ValueError(
                f"s1, s2 and theta must have equal lengths, got {s1.size}, {s2.size}, {theta.size}"
            )
        return self._process(s1, s2, theta)

    def _process(self, s1: np.ndarray, s2: np.ndarray, theta: np.ndarray) -> DemodulatorBlock:
        """:meth:`process` without the input checks."""
        return self._process_sensors(np.stack([s1, s2]), np.sin(theta), np.cos(theta))

    def _process_sensors(self, s: np.ndarray, sin_theta: np.ndarray, cos_theta: np.ndarray) -> DemodulatorBlock:
        """Demodulate [s1, s2] (2, n) [m] with the reference's sin(theta), cos(theta) (n,) (the drive has them)."""
        n = s.shape[1]
        filtered = np.empty((4, n))
        # Mixing with 2 sin(theta), 2 cos(theta) and the low-pass in one pass (sosfilt's arithmetic).
        mix_lowpass(np.ascontiguousarray(s, dtype=float), np.ascontiguousarray(sin_theta, dtype=float),
                    np.ascontiguousarray(cos_theta, dtype=float), self._sos, self._zi, filtered)
        return self.process_filtered(filtered)

    @property
    def lowpass_sos(self) -> np.ndarray:
        """The low-pass sections (n_sections, 6)."""
        return self._sos

    @property
    def lowpass_state(self) -> np.ndarray:
        """The low-pass states of the four mixer channels (n_sections, 4, 2), ``sosfilt``'s layout; callers
        that mix and filter themselves (the instrument's compiled kernel) advance it in place and hand the
        result to :meth:`process_filtered`."""
        return self._zi

    def process_phasor(self, phasor: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs of one block of ``n`` samples from the phasor -z1 conj(z2) (2, n) (z1 = LPF(2 s1 sin) +
        i LPF(2 s1 cos), z2 likewise): Delta phi = its argument, in [-pi, pi) (Eq. 14, 23-24), from
        :func:`dsp_kernels.demodulation.phase_angle` (``arctan2`` within 1 ulp, vectorised near the
        positive real axis, where the running meter's phasor is).

        Returns (index, delta_phi, flow) as :class:`DemodulatorBlock` has them; phi1 and phi2 are not
        formed (the instrument's compiled kernel gives the phasor).
        """
        d = self.params.output_decimation
        first = (-self._sample) % d
        index = self._sample + np.arange(first, n, d, dtype=np.int64)
        self._sample += n
        delta_phi = np.empty(index.size)
        phase_angle(np.ascontiguousarray(phasor[0, first::d]), np.ascontiguousarray(phasor[1, first::d]), delta_phi)
        if delta_phi.size and delta_phi.max() >= np.pi:
            delta_phi[delta_phi >= np.pi] = -np.pi  # [-pi, pi), as mod(phi1 - phi2, 2 pi) - pi
        return index, delta_phi, delta_phi / self.sensitivity_rad_s_per_kg

    def process_filtered(self, filtered: np.ndarray) -> DemodulatorBlock:
        """The outputs (Eq. 23-24, 20) of one block from its low-passed mixer channels (4, n) [m]:
        LPF(2 s1 sin), LPF(2 s1 cos), LPF(2 s2 sin), LPF(2 s2 cos)."""
        n = filtered.shape[1]
        d = self.params.output_decimation
        first = (-self._sample) % d
        index = self._sample + np.arange(first, n, d, dtype=np.int64)
        sel = filtered[:, first::d]
        self._sample += n
        phi1 = np.arctan2(sel[1], sel[0])
        phi2 = np.arctan2(sel[3], sel[2])
        delta_phi = wrapped_difference(phi1, phi2)
        return DemodulatorBlock(index, phi1, phi2, delta_phi, delta_phi / self.sensitivity_rad_s_per_kg)
