"""Excitation generators (Sections 4.2-4.3): multi-sine, single-direction random, floor vibration.

All are seeded block processors with ``next(n) -> (6, n)``, rows in Cartesian order
(:data:`stewart.params.CARTESIAN_AXES`), and give the same samples for any split of a record into blocks.

* :class:`MultiSine`: the paper's multi-sine, lines f_min..f_max every ``line_spacing_hz``, period
  ``period_s``, one table per period played back cyclically. Levels are RMS of the force/moment command
  per direction [N, N m]; ``shaping`` sets relative line amplitudes and ``line_transform`` (6, 6, lines)
  maps the per-direction lines through a matrix per line (e.g. an inverse platform response, so a runner
  can aim at target casing-acceleration spectra).
* :class:`BandLimitedRandom`: Section 4.2.1, Gaussian noise band-passed (Butterworth, sos, carried state)
  in one direction only.
* :class:`FloorVibration`: stationary Gaussian floor acceleration with a given one-sided PSD per
  direction (FIR by frequency sampling, run by overlap-add on fixed internal chunks).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import fft, signal

from paramdoc import documented, param, table
from stewart.params import CARTESIAN_AXES, check_scalar, frozen_array
from dsp_kernels.normal import NormalStream

PHASE_KINDS: tuple[str, ...] = ("schroeder", "random")
#: Energy fraction of the impulse response left out of :func:`noise_gain` (its slowest pole's tail).
NOISE_GAIN_TAIL = 1e-14
#: Internal chunk length of the floor generator's overlap-add (samples); fixed, so output is
#: independent of the caller's block size.
FLOOR_CHUNK = 2**15
#: Relative tolerance for "line frequency is a multiple of 1/period".
GRID_TOL = 1e-9


def _check_int(name: str, value, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _check_fs(fs_hz) -> float:
    if isinstance(fs_hz, bool) or not isinstance(fs_hz, int | float) or not np.isfinite(fs_hz) or fs_hz <= 0:
        raise ValueError(f"fs_hz must be a positive number, got {fs_hz!r}")
    return float(fs_hz)


def _check_n(n) -> int:
    return _check_int("n", n, 0)


# ----------------------------------------------------------------------------------------- multi-sine
@documented
@dataclass(frozen=True)
class MultiSineParams:
    """Multi-sine of Sections 4.2.2 and 4.3 ("a multi-sine signal ... between 1 and 550 Hz").

    Default: lines from 1 to 550 Hz every 1 Hz, period 1 s (one Welch segment).
    """

    f_min_hz: float = param(1.0, "Hz", "Lowest line.")
    f_max_hz: float = param(550.0, "Hz", "Highest line.")
    line_spacing_hz: float = param(1.0, "Hz", "Line spacing, a multiple of 1/period_s.")
    period_s: float = param(1.0, "s", "Period; period_s * fs must be an integer number of samples.")
    phase_kind: str = param(
        "random", "",
        '"random": independent uniform phases per direction and line (directions uncorrelated in time, '
        'crest factor ~3.5); "schroeder": Schroeder\'s low-crest-factor phases (~1.5-1.7), the same law in '
        "every direction, so directions are then fully coherent at every line.",
    )
    rephase_every_period: bool = param(
        True, "",
        'New random phases every period (seeded by period index; with "random" only): over many periods '
        "the six directions are then uncorrelated at every line too (a full-rank 6x6 cross-spectrum); "
        "false keeps the signal periodic.",
    )
    seed: int = param(1, "-", "Phase seed.")
    rms_levels: np.ndarray = param(
        [0.6, 0.6, 0.6, 0.1, 0.1, 0.1], "N, N, N, N m, N m, N m",
        "RMS of the force/moment command per Cartesian direction, before any spectral shaping transform "
        "(line_transform). 0.6 N on the 12 kg platform gives ~0.05 m/s^2 RMS at the casing, the size of "
        "Table 2's experiment 4 (0.0527 m/s^2); 0.1 N m gives ~0.3 rad/s^2.",
    )
    def __post_init__(self) -> None:
        for name in ("f_min_hz", "f_max_hz", "line_spacing_hz", "period_s"):
            object.__setattr__(self, name, check_scalar(f"multisine.{name}", getattr(self, name), positive=True))
        if self.f_max_hz < self.f_min_hz:
            raise ValueError(f"multisine.f_max_hz ({self.f_max_hz}) is below f_min_hz ({self.f_min_hz})")
        for name, val in (("line_spacing_hz", self.line_spacing_hz), ("f_min_hz", self.f_min_hz)):
            cycles = val * self.period_s
            if abs(cycles - round(cycles)) > GRID_TOL * max(cycles, 1):
                raise ValueError(f"multisine.{name} = {val} is not a multiple of 1/period_s = {1 / self.period_s}")
        if self.phase_kind not in PHASE_KINDS:
            raise ValueError(f"multisine.phase_kind must be one of {PHASE_KINDS}, got {self.phase_kind!r}")
        if not isinstance(self.rephase_every_period, bool):
            raise ValueError(f"multisine.rephase_every_period must be a bool, got {self.rephase_every_period!r}")
        if self.rephase_every_period and self.phase_kind != "random":
            raise ValueError("multisine.rephase_every_period needs phase_kind = 'random'")
        _check_int("multisine.seed", self.seed)
        object.__setattr__(self, "rms_levels", frozen_array("multisine.rms_levels", self.rms_levels, (6,), nonneg=True))

    @property
    def line_frequencies_hz(self) -> np.ndarray:
        """The excited lines [Hz]."""
        n = int(round((self.f_max_hz - self.f_min_hz) / self.line_spacing_hz)) + 1
        return self.f_min_hz + self.line_spacing_hz * np.arange(n)


def schroeder_phases(amplitudes: np.ndarray) -> np.ndarray:
    """Schroeder's phases for line amplitudes A_k (1-D): phi_k = -2 pi sum_{l<k} (k - l) A_l^2 / sum A^2.

    For equal amplitudes this is phi_k = -pi k (k - 1) / K (up to a constant), crest factor ~1.6-1.7.
    """
    a2 = np.asarray(amplitudes, dtype=float) ** 2
    total = a2.sum()
    if total == 0:
        return np.zeros_like(a2)
    p = a2 / total
    k = np.arange(a2.size)
    # sum_{l<k} (k - l) p_l = k * cumsum(p)_{k-1} - cumsum(l p_l)_{k-1}
    c0 = np.concatenate([[0.0], np.cumsum(p)[:-1]])
    c1 = np.concatenate([[0.0], np.cumsum(k * p)[:-1]])
    return -2 * np.pi * (k * c0 - c1)


class MultiSine:
    """Multi-sine generator, ``next(n) -> (6, n)`` [N, N m].

    Parameters
    ----------
    params : MultiSineParams
    fs_hz : float
        Sample rate [Hz]; ``period_s * fs_hz`` must be an integer and f_max below Nyquist.
    shaping : array or callable, optional
        Relative amplitude per line, (lines,) or (6, lines), or a function of the line frequencies [Hz]
        returning one of those; non-negative. Default flat. Each direction is scaled to its RMS level.
    line_transform : (6, 6, lines) complex array, optional
        Matrix per line applied to the six directions' complex line amplitudes after level scaling:
        ``C[:, k] <- line_transform[:, :, k] @ C[:, k]`` (then the RMS levels no longer hold).
    """

    def __init__(
        self,
        params: MultiSineParams,
        fs_hz: float,
        shaping: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
        line_transform: np.ndarray | None = None,
    ) -> None:
        self.params = params
        self.fs_hz = _check_fs(fs_hz)
        n_per = params.period_s * self.fs_hz
        if abs(n_per - round(n_per)) > GRID_TOL * n_per:
            raise ValueError(f"period_s * fs_hz = {n_per} is not an integer number of samples")
        self.period_samples = int(round(n_per))
        f = params.line_frequencies_hz
        if f[-1] >= self.fs_hz / 2:
            raise ValueError(f"multisine f_max_hz {f[-1]} is not below Nyquist {self.fs_hz / 2}")
        self.f_hz = f
        self._bins = np.rint(f * params.period_s).astype(int)
        amp = np.ones((6, f.size)) if shaping is None else np.asarray(shaping(f) if callable(shaping) else shaping, float)
        if amp.ndim == 1:
            amp = np.broadcast_to(amp, (6, f.size))
        if amp.shape != (6, f.size) or not np.all(np.isfinite(amp)) or np.any(amp < 0):
            raise ValueError(f"shaping must be non-negative of shape ({f.size},) or (6, {f.size}), got {amp.shape}")
        norm = np.sqrt((amp**2).sum(axis=1) / 2)  # RMS of unit-scaled lines
        scale = np.divide(params.rms_levels, norm, out=np.zeros(6), where=norm > 0)
        self._amp = amp * scale[:, None]
        if line_transform is not None:
            lt = np.asarray(line_transform, dtype=complex)
            if lt.shape != (6, 6, f.size) or not np.all(np.isfinite(lt)):
                raise ValueError(f"line_transform must be finite with shape (6, 6, {f.size}), got {lt.shape}")
        self._transform = None if line_transform is None else lt
        self._period_index = -1
        self._table = np.zeros((6, self.period_samples))
        self.position = 0
        self._fixed = self._build(0) if not params.rephase_every_period else None

    def _phases(self, period_index: int) -> np.ndarray:
        p = self.params
        if p.phase_kind == "schroeder":
            return np.vstack([schroeder_phases(a) for a in self._amp])
        key = [p.seed, period_index] if p.rephase_every_period else [p.seed]
        return np.random.default_rng(key).uniform(0, 2 * np.pi, size=(6, self.f_hz.size))

    def coefficients(self, period_index: int = 0) -> np.ndarray:
        """Complex line amplitudes C (6, lines): x_d(t) = sum_k Re(C_dk exp(2 pi i f_k t)) in that period."""
        c = self._amp * np.exp(1j * self._phases(period_index))
        if self._transform is not None:
            c = np.einsum("ijk,jk->ik", self._transform, c)
        return c

    def _build(self, period_index: int) -> np.ndarray:
        spec = np.zeros((6, self.period_samples // 2 + 1), dtype=complex)
        spec[:, self._bins] = self.coefficients(period_index) * (self.period_samples / 2)
        return fft.irfft(spec, n=self.period_samples, axis=1)

    def period_table(self, period_index: int = 0) -> np.ndarray:
        """One period of the signal (6, period_samples)."""
        return self._fixed if self._fixed is not None else self._build(period_index)

    @property
    def crest_factor(self) -> np.ndarray:
        """Peak / RMS per direction over the first period (6,); NaN for a silent direction."""
        t = self.period_table(0)
        rms = np.sqrt(np.mean(t**2, axis=1))
        return np.divide(np.abs(t).max(axis=1), rms, out=np.full(6, np.nan), where=rms > 0)

    def reset(self) -> None:
        self.position = 0

    def next(self, n: int) -> np.ndarray:
        """The next n samples (6, n)."""
        n = _check_n(n)
        out = np.empty((6, n))
        done = 0
        while done < n:
            k, offset = divmod(self.position, self.period_samples)
            if self._fixed is not None:
                table = self._fixed
            else:
                if k != self._period_index:
                    self._table, self._period_index = self._build(k), k
                table = self._table
            m = min(n - done, self.period_samples - offset)
            out[:, done : done + m] = table[:, offset : offset + m]
            done += m
            self.position += m
        return out


# ------------------------------------------------------------------------------ band-limited random
@documented
@dataclass(frozen=True)
class BandLimitedRandomParams:
    """Random excitation in one direction only (Section 4.2.1): Gaussian noise band-passed to the band."""

    f_low_hz: float = param(1.0, "Hz", "Lower band edge of the Butterworth band-pass.")
    f_high_hz: float = param(550.0, "Hz", "Upper band edge of the Butterworth band-pass.")
    order: int = param(4, "-", "Butterworth band-pass order (per edge).")
    direction: str = param("y", "", "One of x, y, z, theta_x, theta_y, theta_z (stewart.params.CARTESIAN_AXES).")
    rms_level: float = param(0.6, "N or N m", "RMS of the force/moment command.")
    seed: int = param(2, "-", "Noise seed.")
    def __post_init__(self) -> None:
        for name in ("f_low_hz", "f_high_hz"):
            object.__setattr__(self, name, check_scalar(f"random.{name}", getattr(self, name), positive=True))
        if self.f_high_hz <= self.f_low_hz:
            raise ValueError(f"random.f_high_hz ({self.f_high_hz}) must exceed f_low_hz ({self.f_low_hz})")
        _check_int("random.order", self.order, 1)
        if self.direction not in CARTESIAN_AXES:
            raise ValueError(f"random.direction must be one of {CARTESIAN_AXES}, got {self.direction!r}")
        object.__setattr__(self, "rms_level", check_scalar("random.rms_level", self.rms_level, nonneg=True))
        _check_int("random.seed", self.seed)

    @property
    def axis(self) -> int:
        """Row index of the excited direction."""
        return CARTESIAN_AXES.index(self.direction)


def noise_gain(sos: np.ndarray) -> float:
    """sqrt(sum h[k]^2) of a stable digital filter: the output RMS per unit-variance white input.

    Summed over the impulse response until its slowest pole has decayed to
    :data:`NOISE_GAIN_TAIL` in energy (a grid integral of |H|^2 would need a very fine grid for a 1 Hz
    band edge at 24 kHz).
    """
    _, poles, _ = signal.sos2zpk(sos)
    r = float(np.abs(poles).max())
    if r >= 1:
        raise ValueError(f"filter is not stable (pole radius {r})")
    n = int(np.ceil(np.log(NOISE_GAIN_TAIL) / (2 * np.log(r)))) + 1
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = signal.sosfilt(sos, impulse)
    return float(np.sqrt(np.sum(h**2)))


class BandLimitedRandom:
    """Gaussian band-limited noise in one direction, ``next(n) -> (6, n)`` (other rows zero).

    The white noise is scaled by the filter's noise gain so the output RMS is ``rms_level`` in
    expectation: sigma_w^2 * (1/pi) int_0^pi |H|^2 d omega = rms^2.
    """

    def __init__(self, params: BandLimitedRandomParams, fs_hz: float) -> None:
        self.params = params
        self.fs_hz = _check_fs(fs_hz)
        if params.f_high_hz >= self.fs_hz / 2:
            raise ValueError(f"random.f_high_hz {params.f_high_hz} is not below Nyquist {self.fs_hz / 2}")
        self.sos = signal.butter(params.order, [params.f_low_hz, params.f_high_hz], btype="bandpass",
                                 fs=self.fs_hz, output="sos")
        self.noise_gain = noise_gain(self.sos)
        self.reset()

    def reset(self) -> None:
        self._rng = NormalStream(self.params.seed)
        self._zi = np.zeros((self.sos.shape[0], 2))

    def next(self, n: int) -> np.ndarray:
        n = _check_n(n)
        w = self._rng.standard_normal(n) * (self.params.rms_level / self.noise_gain)
        y, self._zi = signal.sosfilt(self.sos, w, zi=self._zi)
        out = np.zeros((6, n))
        out[self.params.axis] = y
        return out


# ---------------------------------------------------------------------------------- floor vibration
@documented
@dataclass(frozen=True)
class FloorVibrationParams:
    """Floor vibration entering through the legs: stationary Gaussian noise per direction with a one-sided PSD.

    The PSD is interpolated log-log between the points (linearly where a value is 0) and is zero outside
    them. The default is illustrative, not from the paper: translations follow VC-C (12.5 um/s RMS per
    1/3 octave) up to 80 Hz, PSD = (2 pi f)^2 v^2 / (0.2316 f), then roll off; rotations are 1e-2 of that
    per rad^2/m^2.
    """

    seed: int = param(3, "-", "Noise seed.")
    numtaps: int = param(
        8191, "-", "Length of the FIR shaping filter (odd); its resolution is about 2 fs / numtaps."
    )
    f_hz: np.ndarray = param([1.0, 10.0, 80.0, 200.0, 550.0], "Hz", "Increasing positive PSD breakpoints.")
    psd: np.ndarray = param(
        [
            [2.66e-8, 2.66e-7, 2.13e-6, 2.13e-6, 1.0e-7],
            [2.66e-8, 2.66e-7, 2.13e-6, 2.13e-6, 1.0e-7],
            [2.66e-8, 2.66e-7, 2.13e-6, 2.13e-6, 1.0e-7],
            [2.66e-10, 2.66e-9, 2.13e-8, 2.13e-8, 1.0e-9],
            [2.66e-10, 2.66e-9, 2.13e-8, 2.13e-8, 1.0e-9],
            [2.66e-10, 2.66e-9, 2.13e-8, 2.13e-8, 1.0e-9],
        ],
        "(m/s^2)^2/Hz for x, y, z; (rad/s^2)^2/Hz for theta_x, theta_y, theta_z",
        "One-sided PSD per direction (rows x, y, z, theta_x, theta_y, theta_z) at f_hz.",
    )
    def __post_init__(self) -> None:
        _check_int("floor.seed", self.seed)
        _check_int("floor.numtaps", self.numtaps, 3)
        if self.numtaps % 2 == 0:
            raise ValueError(f"floor.numtaps must be odd, got {self.numtaps}")
        f = np.asarray(self.f_hz, dtype=float)
        if f.ndim != 1 or f.size < 2:
            raise ValueError(f"floor.f_hz must be a 1-D array of at least 2 points, got shape {f.shape}")
        f = frozen_array("floor.f_hz", f, f.shape, positive=True)
        if np.any(np.diff(f) <= 0):
            raise ValueError(f"floor.f_hz must be strictly increasing, got {f}")
        object.__setattr__(self, "f_hz", f)
        object.__setattr__(self, "psd", frozen_array("floor.psd", self.psd, (6, f.size), nonneg=True))


def interpolate_psd(f_points: np.ndarray, psd_points: np.ndarray, f_hz: np.ndarray) -> np.ndarray:
    """PSD (6, nf) at ``f_hz``: log-log between breakpoints (linear where a value is 0), 0 outside."""
    f = np.asarray(f_hz, dtype=float)
    out = np.zeros((psd_points.shape[0], f.size))
    inside = (f >= f_points[0]) & (f <= f_points[-1])
    fi = f[inside]
    for d, row in enumerate(psd_points):
        if np.all(row > 0):
            out[d, inside] = np.exp(np.interp(np.log(fi), np.log(f_points), np.log(row)))
        else:
            out[d, inside] = np.interp(fi, f_points, row)
    return out


class FloorVibration:
    """Floor acceleration generator, ``next(n) -> (6, n)`` [m/s^2, rad/s^2], directions independent.

    Unit white noise has the one-sided PSD 2/fs, so the shaping FIR's magnitude is sqrt(PSD fs / 2)
    (designed by frequency sampling with :func:`scipy.signal.firwin2`). Noise is drawn and filtered in
    fixed chunks of :data:`FLOOR_CHUNK` samples (overlap-add), keyed on the absolute sample index, and
    buffered, so the output does not depend on how the caller splits the record. The FIR's group delay
    (numtaps // 2 samples) is not removed: the process is stationary, only its start-up is affected,
    which the first ``numtaps`` samples show as a ramp-in.
    """

    def __init__(self, params: FloorVibrationParams, fs_hz: float) -> None:
        self.params = params
        self.fs_hz = _check_fs(fs_hz)
        nyq = self.fs_hz / 2
        grid = np.linspace(0.0, nyq, max(params.numtaps, 1025))
        gain = np.sqrt(interpolate_psd(params.f_hz, params.psd, grid) * self.fs_hz / 2)
        self.taps = np.vstack([signal.firwin2(params.numtaps, grid, g, fs=self.fs_hz) for g in gain])
        self._nfft = fft.next_fast_len(FLOOR_CHUNK + params.numtaps - 1)
        self._taps_f = fft.rfft(self.taps, n=self._nfft, axis=1)
        self.reset()

    def reset(self) -> None:
        self._rng = NormalStream(self.params.seed)
        self._tail = np.zeros((6, self.params.numtaps - 1))
        self._buffer = np.zeros((6, 0))

    def _chunk(self) -> np.ndarray:
        w = self._rng.standard_normal((FLOOR_CHUNK, 6)).T
        y = fft.irfft(fft.rfft(w, n=self._nfft, axis=1) * self._taps_f, n=self._nfft, axis=1)
        L = self.params.numtaps - 1
        y[:, :L] += self._tail
        self._tail = y[:, FLOOR_CHUNK : FLOOR_CHUNK + L].copy()
        return y[:, :FLOOR_CHUNK]

    def next(self, n: int) -> np.ndarray:
        n = _check_n(n)
        parts = [self._buffer]
        have = self._buffer.shape[1]
        while have < n:
            c = self._chunk()
            parts.append(c)
            have += c.shape[1]
        data = np.concatenate(parts, axis=1)
        self._buffer = data[:, n:]
        return data[:, :n]

    def psd_at(self, f_hz: np.ndarray) -> np.ndarray:
        """The realised one-sided PSD (6, nf) at ``f_hz``: |H(f)|^2 * 2 / fs."""
        f = np.asarray(f_hz, dtype=float)
        out = np.empty((6, f.size))
        for d, taps in enumerate(self.taps):
            _, h = signal.freqz(taps, worN=f, fs=self.fs_hz)
            out[d] = np.abs(h) ** 2 * 2 / self.fs_hz
        return out


@documented
@dataclass(frozen=True)
class ExcitationParams:
    """The excitation signals of Sections 4.2-4.3 (``[excitation]``): multi-sine, single-direction random, floor."""

    multisine: MultiSineParams = table(MultiSineParams)
    random: BandLimitedRandomParams = table(BandLimitedRandomParams)
    floor: FloorVibrationParams = table(FloorVibrationParams)
    def __post_init__(self) -> None:
        for name, cls in (("multisine", MultiSineParams), ("random", BandLimitedRandomParams),
                          ("floor", FloorVibrationParams)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"excitation.{name} must be a {cls.__name__}")
