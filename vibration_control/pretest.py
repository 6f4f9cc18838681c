"""The low-level pre-test: the 6x6 drive-to-casing FRF matrix from a periodic orthogonal multi-sine.

The controller drives its six outputs (coil current commands) with six orthogonal random-phase
realisations of a multi-sine (phases of :func:`estimator.multisine.orthogonal_phases`), flat above a
corner frequency and rising as 1/f^2 below it (``corner_hz``), each
``transient_periods`` periods (discarded) plus ``periods`` periods (averaged), and estimates the
leakage-free FRF ``H(f_k)`` from drive to the casing accelerations reconstructed from the leg
accelerometers (Eq. 30), with its noise level from the period scatter
(:class:`estimator.periodic_frf.PeriodicFrfEstimator`). The pre-test grid is coarser than a fine run grid
(a shaker's response is smooth: its suspension modes are a few hertz wide); :meth:`PretestResult.at`
interpolates it to any run's lines with a complex cubic spline of its inverse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft
from scipy.interpolate import CubicSpline
from scipy.ndimage import uniform_filter1d

from estimator.multisine import orthogonal_phases
from estimator.periodic_frf import PeriodicFrfEstimator, PeriodicFrfParams
from paramdoc import documented, param
from vibration_control.periodic import periodic_copy

N_CHANNELS = 6


@documented
@dataclass(frozen=True)
class PretestParams:
    """The low-level pre-test (drive space, six orthogonal realisations, flat above a corner frequency)."""

    line_spacing_hz: float = param(
        0.5, "Hz", "Line spacing of the pre-test multi-sine (period 1 / spacing); fs / spacing must be whole. "
        "0.5 Hz puts about three lines in the half-power band of a shaker mode at 20 Hz with 3 % damping.",
    )
    line_amplitude: float = param(
        4.0e-4, "A", "Peak amplitude of every pre-test line above the corner (the pre-test level): on the default "
        "0.5 Hz grid over 1-550 Hz about 0.01 A RMS per channel above the corner, moving the default "
        "platform's casing 0.03 m/s^2 RMS in z (its suspension modes).",
    )
    corner_hz: float = param(
        20.0, "Hz", "Below this frequency the line amplitudes rise as (corner / f)^2: a shaker's casing "
        "acceleration per drive falls as f^2 below its suspension modes (about 22 Hz here, Section 4.1), so "
        "the rise keeps the pre-test's signal-to-noise ratio down to the lowest line.",
    )
    max_rise_db: float = param(40.0, "dB", "Cap of that low-frequency rise of the line amplitudes.")
    transient_periods: int = param(1, "-", "Periods discarded after each realisation change.")
    periods: int = param(2, "-", "Periods averaged per realisation (>= 2: the noise level needs their scatter).")
    margin_lines: int = param(
        2, "-", "Pre-test lines beyond each end of the run's band, so the interpolation never extrapolates far.",
    )
    seed: int = param(9, "-", "Seed of the pre-test's random phases.")

    def __post_init__(self) -> None:
        for name in ("line_spacing_hz", "line_amplitude", "corner_hz", "max_rise_db"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
                raise ValueError(f"pretest.{name} must be a positive number, got {v!r}")
        for name, low in (("transient_periods", 0), ("periods", 2), ("margin_lines", 0), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"pretest.{name} must be an integer >= {low}, got {v!r}")

    @property
    def frf_params(self) -> PeriodicFrfParams:
        return PeriodicFrfParams(N_CHANNELS, self.transient_periods, self.periods)


@dataclass(frozen=True, eq=False)
class PretestResult:
    """The measured drive-to-casing FRF at the pre-test lines.

    Attributes
    ----------
    f_hz : ndarray, shape (n_lines,)
        Pre-test lines [Hz].
    H : ndarray, shape (n_lines, 6, 6), complex
        ``H[k, o, i]``: casing direction o per drive channel i [(m/s^2)/A, (rad/s^2)/A].
    sigma_noise : ndarray, shape (n_lines, 6, 6)
        Standard deviation of H from the period scatter, the same units.
    duration_s : float
        Length of the pre-test [s].
    drive_amplitude : ndarray, shape (n_lines,)
        Peak amplitude of each pre-test line on every drive channel [A].
    periods : int
        Periods averaged per realisation.
    period_s : float
        Pre-test period [s] (the line spacing is its inverse).
    """

    f_hz: np.ndarray
    H: np.ndarray
    sigma_noise: np.ndarray
    duration_s: float
    drive_amplitude: np.ndarray
    periods: int
    period_s: float

    @property
    def relative_noise(self) -> np.ndarray:
        """Noise of H relative to its size per line, ``||sigma||_F / ||H||_F`` (n_lines,) [-]."""
        return np.linalg.norm(self.sigma_noise, axis=(1, 2)) / np.linalg.norm(self.H, axis=(1, 2))

    def noise_psd(self, f_hz: np.ndarray) -> np.ndarray:
        """The casing accelerations' noise as a one-sided PSD (6, n) at ``f_hz`` [unit^2/Hz], measured.

        From the period scatter: with six orthogonal realisations of line amplitude a, ``var H[o, i] =
        sigma_c,o^2 / (6 P a^2)`` for a single period's line noise ``sigma_c,o^2 = E|c_o|^2``, and by the line
        convention of :mod:`vibration_control.spec` ``sigma_c^2 = 2 S df``. Averaged over the inputs and
        over +-10 neighbouring lines (a per-line estimate has few degrees of freedom), held beyond the ends.
        """
        var_c = N_CHANNELS * self.periods * self.drive_amplitude**2 * np.mean(self.sigma_noise**2, axis=2).T
        smooth = uniform_filter1d(var_c, size=21, axis=1, mode="nearest")
        s = smooth * self.period_s / 2.0  # S = sigma_c^2 / (2 df), df = 1 / period
        f = np.clip(np.asarray(f_hz, dtype=float), self.f_hz[0], self.f_hz[-1])
        return np.array([np.interp(f, self.f_hz, row) for row in s])

    def information(self, f_hz: np.ndarray, period_s: float) -> np.ndarray:
        """How many measured periods of ``period_s`` the pre-test's H is worth, per unit drive (n,) [1/A^2].

        The least-squares covariance of a row of H is ``sigma_c^2 / (6 P a^2) I`` (orthogonal realisations,
        pre-test period T_p), and a run's period T sees the white noise ``sigma_c^2 T_p / T``: in units of
        the run's measurement noise the pre-test is worth ``6 P a^2 T_p / T`` per direction of drive.
        """
        f = np.clip(np.asarray(f_hz, dtype=float), self.f_hz[0], self.f_hz[-1])
        a2 = np.exp(np.interp(f, self.f_hz, np.log(self.drive_amplitude**2)))
        return N_CHANNELS * self.periods * a2 * self.period_s / period_s

    def at(self, f_hz: np.ndarray) -> np.ndarray:
        """H interpolated to ``f_hz`` (n, 6, 6), held constant beyond the ends.

        The complex cubic spline runs through ``H^-1`` (casing to drive), not H: a shaker's inverse
        response is smooth where H has its resonances (for a mass-spring-damper it is a low-order
        polynomial in 1/f), so a few lines per resonance width interpolate it closely.
        """
        f = np.clip(np.asarray(f_hz, dtype=float), self.f_hz[0], self.f_hz[-1])
        return np.linalg.inv(CubicSpline(self.f_hz, np.linalg.inv(self.H), axis=0)(f))


class Pretest:
    """Drive and analysis of the pre-test for a run whose lines span [f_low, f_high].

    Parameters
    ----------
    params : PretestParams
    fs_hz : float
        Sample rate [Hz].
    f_low_hz, f_high_hz : float
        The run's lowest and highest line [Hz]; the pre-test grid covers them with ``margin_lines``.
    """

    def __init__(self, params: PretestParams, fs_hz: float, f_low_hz: float, f_high_hz: float) -> None:
        n_float = fs_hz / params.line_spacing_hz
        n = int(round(n_float))
        if abs(n - n_float) > 1e-9 * n_float:
            raise ValueError(f"fs_hz / pretest.line_spacing_hz = {n_float} must be a whole number of samples")
        df = fs_hz / n
        k_lo = max(1, int(np.floor(f_low_hz / df + 1e-9)) - params.margin_lines)
        k_hi = min((n - 1) // 2, int(np.ceil(f_high_hz / df - 1e-9)) + params.margin_lines)
        if k_hi - k_lo < 3:
            raise ValueError(f"the pre-test grid ({df} Hz) has fewer than 4 lines in {f_low_hz}..{f_high_hz} Hz")
        self.params = params
        self.fs_hz = float(fs_hz)
        self.period_samples = n
        self.bins = np.arange(k_lo, k_hi + 1)
        f = self.bins * df
        amp = params.line_amplitude * np.minimum((params.corner_hz / f) ** 2, 10 ** (params.max_rise_db / 20))
        amp = np.maximum(amp, params.line_amplitude)
        spec = np.zeros((N_CHANNELS, N_CHANNELS, n // 2 + 1), dtype=complex)
        spec[:, :, self.bins] = amp * orthogonal_phases(N_CHANNELS, self.bins.size, N_CHANNELS,
                                                        np.random.default_rng(params.seed))
        self._waves = fft.irfft(spec * (n / 2.0), n=n, axis=-1)  # (6 realisations, 6 channels, N) [A]
        self._amp = amp
        self._block = params.transient_periods + params.periods
        self.n_samples = N_CHANNELS * self._block * n
        self._estimator = PeriodicFrfEstimator(params.frf_params, self.fs_hz, n, self.bins, N_CHANNELS,
                                               N_CHANNELS)

    def drive(self, start: int, n: int) -> np.ndarray:
        """Drive samples ``start .. start + n - 1`` (6, n) [A] inside the pre-test."""
        out = np.empty((N_CHANNELS, n))
        per_realisation = self._block * self.period_samples
        j = 0
        while j < n:  # realisation by realisation: each is its own period repeated
            r, offset = divmod(start + j, per_realisation)
            m = min(n - j, per_realisation - offset)
            periodic_copy(self._waves[r], start + j, out[:, j:j + m])
            j += m
        return out

    def process(self, start: int, casing: np.ndarray) -> None:
        """Casing accelerations (6, n) of samples ``start ..`` (only those inside the pre-test are used)."""
        n = min(casing.shape[1], self.n_samples - start)
        if n > 0:
            self._estimator.process(self.drive(start, n), casing[:, :n])

    @property
    def complete(self) -> bool:
        return self._estimator.complete

    def result(self) -> PretestResult:
        frf = self._estimator.result()
        return PretestResult(
            f_hz=frf.f_hz,
            H=np.transpose(frf.H, (2, 0, 1)),
            sigma_noise=np.transpose(frf.sigma_noise, (2, 0, 1)),
            duration_s=self.n_samples / self.fs_hz,
            drive_amplitude=self._amp.copy(),
            periods=self.params.periods,
            period_s=self.period_samples / self.fs_hz,
        )
