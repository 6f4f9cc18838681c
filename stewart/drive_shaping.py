"""Drive shaping: force commands chosen so the casing sees intended acceleration levels.

An experiment states what the *casing* should feel (RMS accelerations at the meter origin); the
platform only takes force commands. This module turns one into the other with the platform's own
frequency response (:func:`stewart.linear.frequency_response`), exactly as a test engineer would
pre-compute drive levels from a measured platform response:

* band-limited random forces: the casing variance is linear in the six force variances, so the force
  levels come from a non-negative least-squares solve of that 6x6 system;
* multi-sine: each line's six complex force amplitudes are the inverse platform response times the
  intended casing line amplitudes, so the casing spectrum is flat at the lines.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import optimize, signal

from stewart.excitation import BandLimitedRandomParams, MultiSine, MultiSineParams, noise_gain
from stewart.linear import frequency_response
from stewart.params import PlatformParams
from dsp_kernels.normal import NormalStream

#: Frequency step of the grid on which force-to-casing variance gains are integrated [Hz]; the platform's
#: suspension peaks (zeta ~0.03 at ~22 Hz) are ~1.3 Hz wide, the band edges ~1 Hz.
GAIN_GRID_STEP_HZ = 0.05


class RandomForces:
    """Independent band-limited random force commands in all six directions, ``next(n) -> (6, n)``.

    The same signal law as :class:`stewart.excitation.BandLimitedRandom` (white Gaussian noise scaled by
    the filter's noise gain, Butterworth band-pass with carried state), run as one (6, n) filter call per
    block; each direction draws from its own generator (``seed + d``), so a direction's signal does not
    depend on which others are active.

    Parameters
    ----------
    base : BandLimitedRandomParams
        Band and order (its direction, level and seed are not used).
    force_rms : (6,) array
        RMS of the force/moment command per Cartesian direction [N, N m].
    fs_hz : float
        Sample rate [Hz].
    seed : int
        Seed of the first direction.
    """

    def __init__(self, base: BandLimitedRandomParams, force_rms: np.ndarray, fs_hz: float, seed: int) -> None:
        rms = np.asarray(force_rms, dtype=float)
        if rms.shape != (6,) or np.any(~np.isfinite(rms)) or np.any(rms < 0):
            raise ValueError(f"force_rms must be 6 non-negative values, got {force_rms!r}")
        if base.f_high_hz >= fs_hz / 2:
            raise ValueError(f"random.f_high_hz {base.f_high_hz} is not below Nyquist {fs_hz / 2}")
        self.sos = signal.butter(base.order, [base.f_low_hz, base.f_high_hz], btype="bandpass", fs=fs_hz,
                                 output="sos")
        self._active = np.flatnonzero(rms > 0)
        self._scale = (rms[self._active] / noise_gain(self.sos))[:, None]
        self._rngs = [NormalStream(seed + int(d)) for d in self._active]
        self._zi = np.zeros((self.sos.shape[0], self._active.size, 2))

    def next(self, n: int) -> np.ndarray:
        out = np.zeros((6, n))
        if self._active.size:
            w = np.empty((self._active.size, n))
            for row, rng in zip(w, self._rngs, strict=True):
                rng.fill(row)
            w *= self._scale
            out[self._active], self._zi = signal.sosfilt(self.sos, w, axis=-1, zi=self._zi)
        return out


def casing_variance_gains(platform: PlatformParams, band: BandLimitedRandomParams, fs_hz: float) -> np.ndarray:
    """G (6, 6): casing variance in direction i per unit force variance in direction j [(m/s^2)^2/N^2].

    For a band-limited white force of variance F_j^2 (Butterworth band-pass |B|^2 of ``band``), the casing
    acceleration variance is sum_j G_ij F_j^2 with G_ij = int |H_ij|^2 |B|^2 df / int |B|^2 df.
    """
    f = np.arange(GAIN_GRID_STEP_HZ, fs_hz / 2, GAIN_GRID_STEP_HZ)
    sos = signal.butter(band.order, [band.f_low_hz, band.f_high_hz], btype="bandpass", fs=fs_hz, output="sos")
    _, b = signal.sosfreqz(sos, worN=f, fs=fs_hz)
    b2 = np.abs(b) ** 2
    keep = b2 > 1e-12 * b2.max()  # outside the band the gain is negligible: skip those frequencies
    h = frequency_response(platform, f[keep], fs_hz=fs_hz)
    return np.einsum("ijk,k->ij", np.abs(h) ** 2, b2[keep]) / b2[keep].sum()


def random_force_levels(gains: np.ndarray, casing_rms: np.ndarray) -> np.ndarray:
    """Force RMS per direction (6,) [N, N m] giving the casing RMS values ``casing_rms`` (6,).

    Solves G F^2 = a^2 for non-negative F^2 (NNLS); raises if the targets cannot be met within 1 %.
    """
    target = np.asarray(casing_rms, dtype=float) ** 2
    f2, _ = optimize.nnls(gains, target)
    achieved = np.sqrt(gains @ f2)
    if np.any(np.abs(achieved - np.sqrt(target)) > 0.01 * np.sqrt(target) + 1e-15):
        raise ValueError(f"casing RMS {np.sqrt(target)} cannot be reached with random forces (best {achieved})")
    return np.sqrt(f2)


def flat_casing_multisine(platform: PlatformParams, params: MultiSineParams, casing_rms: np.ndarray,
                          fs_hz: float) -> MultiSine:
    """A multi-sine whose casing accelerations are flat over the lines with RMS ``casing_rms`` (6,).

    The line amplitudes are set in casing coordinates (levels = ``casing_rms``) and mapped to forces by
    the inverse of the exact-ZOH platform response at each line.
    """
    lines = params.line_frequencies_hz
    h = frequency_response(platform, lines, fs_hz=fs_hz)
    inverse = np.linalg.inv(np.moveaxis(h, -1, 0))  # (lines, 6, 6)
    return MultiSine(replace(params, rms_levels=np.asarray(casing_rms, dtype=float)), fs_hz,
                     line_transform=np.moveaxis(inverse, 0, -1))
