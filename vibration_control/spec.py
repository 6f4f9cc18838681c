"""Test specifications of a vibration-control run: per-direction breakpoint PSDs, bands and limits.

A specification gives, for each of the six casing directions at the meter origin (Eq. 30: a_x, a_y, a_z
[m/s^2], alpha_Rx, alpha_Ry, alpha_Rz [rad/s^2], here named x, y, z, theta_x, theta_y, theta_z), a
one-sided target PSD G(f) as breakpoints interpolated log-log (straight lines on a log-log plot, as
controller specifications are written), zero outside the first and last breakpoint, with a tolerance
band, an abort band and an RMS limit.

PSD/line convention. A multi-sine realises a PSD on a grid of lines spaced df: the line at f_k is a sine
``A_k cos(2 pi f_k t + phi_k)`` with ``A_k = sqrt(2 G(f_k) df)``, so its power ``A_k^2 / 2 = G(f_k) df``
is the PSD integrated over the line's share of the band, and the multi-sine's mean square equals the
integral of G over the grid. Line amplitudes in this package are the complex peak amplitudes
``c_k = A_k exp(j phi_k)`` (``x(t) = Re sum_k c_k exp(j 2 pi f_k t)``); for a whole period of N samples
``c_k = 2 X(k)`` with the DFT ``X(k) = (1/N) sum_n x[n] exp(-2 pi j k n / N)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paramdoc import documented, param, table

#: The six controlled directions, in the order of the casing accelerations (Eq. 30).
DIRECTIONS: tuple[str, ...] = ("x", "y", "z", "theta_x", "theta_y", "theta_z")


def _finite_list(name: str, value, *, positive: bool = False) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a list of numbers, got {value!r}") from exc
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a non-empty list of finite numbers, got {value!r}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be positive, got {value!r}")
    return tuple(float(v) for v in arr)


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return float(value)


@documented
@dataclass(frozen=True)
class DirectionSpec:
    """The target of one direction: a breakpoint PSD with its tolerance and abort bands and RMS limit.

    Units follow the direction: m/s^2 for x, y, z, rad/s^2 for theta_x, theta_y, theta_z.
    """

    frequencies_hz: tuple = param(
        [5.0, 500.0], "Hz", "Breakpoint frequencies of the target PSD, strictly increasing; the PSD is 0 "
        "outside [first, last].",
    )
    levels: tuple = param(
        [1.0e-6, 1.0e-6], "(m/s^2)^2/Hz or (rad/s^2)^2/Hz",
        "One-sided target PSD at the breakpoints (positive), interpolated log-log between them.",
    )
    tolerance_db: float = param(
        3.0, "dB", "Tolerance band +-tolerance_db of every 1/6-octave band level about the target.",
    )
    abort_db: float = param(
        6.0, "dB", "Abort band: the run stops when a 1/6-octave band level leaves +-abort_db about the "
        "target of the current level.",
    )
    rms_limit: float = param(
        0.0, "m/s^2 or rad/s^2", "The run stops when the direction's measured RMS exceeds this; 0: no limit.",
    )

    def __post_init__(self) -> None:
        f = _finite_list("frequencies_hz", self.frequencies_hz, positive=True)
        g = _finite_list("levels", self.levels, positive=True)
        if len(f) != len(g):
            raise ValueError(f"frequencies_hz ({len(f)}) and levels ({len(g)}) must have the same length")
        if np.any(np.diff(f) <= 0):
            raise ValueError(f"frequencies_hz must increase strictly, got {list(f)}")
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "levels", g)
        tol = _positive("tolerance_db", self.tolerance_db)
        abort = _positive("abort_db", self.abort_db)
        if abort < tol:
            raise ValueError(f"abort_db ({abort}) must not be narrower than tolerance_db ({tol})")
        object.__setattr__(self, "tolerance_db", tol)
        object.__setattr__(self, "abort_db", abort)
        lim = self.rms_limit
        if isinstance(lim, bool) or not isinstance(lim, int | float) or not np.isfinite(lim) or lim < 0:
            raise ValueError(f"rms_limit must be a non-negative number, got {lim!r}")
        object.__setattr__(self, "rms_limit", float(lim))

    def psd(self, f_hz: np.ndarray) -> np.ndarray:
        """Target PSD at ``f_hz`` [unit^2/Hz]: log-log interpolation, 0 outside the breakpoints."""
        f = np.asarray(f_hz, dtype=float)
        fb, gb = np.log(self.frequencies_hz), np.log(self.levels)
        out = np.zeros(f.shape)
        inside = (f >= self.frequencies_hz[0]) & (f <= self.frequencies_hz[-1])
        out[inside] = np.exp(np.interp(np.log(f[inside]), fb, gb))
        return out


@documented
@dataclass(frozen=True)
class ControlSpec:
    """A test specification: the six directions' targets and the band the control accuracy is judged on."""

    x: DirectionSpec = table(DirectionSpec, "a_x at the meter origin [m/s^2].")
    y: DirectionSpec = table(DirectionSpec, "a_y at the meter origin [m/s^2].")
    z: DirectionSpec = table(DirectionSpec, "a_z at the meter origin [m/s^2].")
    theta_x: DirectionSpec = table(DirectionSpec, "alpha_Rx at the meter origin [rad/s^2].")
    theta_y: DirectionSpec = table(DirectionSpec, "alpha_Ry at the meter origin [rad/s^2].")
    theta_z: DirectionSpec = table(DirectionSpec, "alpha_Rz at the meter origin [rad/s^2].")
    control_band_hz: tuple = param(
        [5.0, 500.0], "Hz", "Band [low, high] over which the control error is reported (issue 9: 5-500 Hz).",
    )

    def __post_init__(self) -> None:
        for name in DIRECTIONS:
            if not isinstance(getattr(self, name), DirectionSpec):
                raise ValueError(f"{name} must be a DirectionSpec, got {type(getattr(self, name)).__name__}")
        band = _finite_list("control_band_hz", self.control_band_hz, positive=True)
        if len(band) != 2 or band[1] <= band[0]:
            raise ValueError(f"control_band_hz must be [low, high] with low < high, got {list(band)}")
        object.__setattr__(self, "control_band_hz", band)

    @property
    def directions(self) -> tuple[DirectionSpec, ...]:
        """The six direction specs in :data:`DIRECTIONS` order."""
        return tuple(getattr(self, name) for name in DIRECTIONS)

    def psd(self, f_hz: np.ndarray) -> np.ndarray:
        """Target PSDs (6, n) at ``f_hz`` [unit^2/Hz]."""
        return np.array([d.psd(f_hz) for d in self.directions])

    def line_amplitudes(self, f_hz: np.ndarray, df_hz: float) -> np.ndarray:
        """Peak line amplitudes (6, n) ``A = sqrt(2 G(f) df)`` of a multi-sine on lines spaced ``df_hz``."""
        return np.sqrt(2.0 * self.psd(f_hz) * _positive("df_hz", df_hz))


@dataclass(frozen=True, eq=False)
class LineGrid:
    """The lines of a periodic multi-sine: DFT bins ``k`` of a period of N samples at ``fs_hz``.

    Attributes
    ----------
    fs_hz : float
        Sample rate [Hz].
    period_samples : int
        Period N [samples]; the line spacing is ``df = fs / N``.
    bins : ndarray of int, shape (n_lines,)
        Excited bins, strictly increasing within (0, N/2).
    """

    fs_hz: float
    period_samples: int
    bins: np.ndarray

    def __post_init__(self) -> None:
        fs = _positive("fs_hz", self.fs_hz)
        n = self.period_samples
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 4:
            raise ValueError(f"period_samples must be an integer >= 4, got {n!r}")
        bins = np.asarray(self.bins)
        if bins.ndim != 1 or bins.size == 0 or not np.issubdtype(bins.dtype, np.integer):
            raise ValueError("bins must be a non-empty 1-D integer array")
        if np.any(np.diff(bins) <= 0) or bins[0] <= 0 or 2 * bins[-1] >= n:
            raise ValueError(f"bins must increase strictly within (0, {n / 2}), got {bins[0]}..{bins[-1]}")
        bins = bins.astype(int)
        bins.setflags(write=False)
        object.__setattr__(self, "fs_hz", fs)
        object.__setattr__(self, "period_samples", int(n))
        object.__setattr__(self, "bins", bins)

    @classmethod
    def spanning(cls, fs_hz: float, line_spacing_hz: float, f_low_hz: float, f_high_hz: float) -> LineGrid:
        """Every line ``k df`` with ``f_low <= k df <= f_high``; ``fs / df`` must be a whole number of samples."""
        df = _positive("line_spacing_hz", line_spacing_hz)
        n_float = _positive("fs_hz", fs_hz) / df
        n = int(round(n_float))
        if abs(n - n_float) > 1e-9 * n_float:
            raise ValueError(f"fs_hz / line_spacing_hz = {n_float} must be a whole number of samples")
        k_lo = max(1, int(np.ceil(f_low_hz / df - 1e-9)))
        k_hi = min((n - 1) // 2, int(np.floor(f_high_hz / df + 1e-9)))
        if k_hi < k_lo:
            raise ValueError(f"no line of spacing {df} Hz within {f_low_hz}..{f_high_hz} Hz below Nyquist")
        return cls(float(fs_hz), n, np.arange(k_lo, k_hi + 1))

    @property
    def df_hz(self) -> float:
        """Line spacing fs / N [Hz]."""
        return self.fs_hz / self.period_samples

    @property
    def f_hz(self) -> np.ndarray:
        """Line frequencies [Hz]."""
        return self.bins * self.df_hz

    @property
    def period_s(self) -> float:
        """Period N / fs [s]."""
        return self.period_samples / self.fs_hz
