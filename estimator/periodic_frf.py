"""Leakage-free MIMO FRF from periodic multi-sines with several phase realisations.

The method of Pintelon & Schoukens ("System Identification: A Frequency Domain Approach", 2nd ed.,
Sections 2.5-2.7 and 3.7, the "multiple experiment" MIMO FRF with random-phase realisations): the
excitation is periodic with N samples per period, so in steady state the DFT of one whole period
sees the excited lines k exactly, without leakage and without a window. The record is a sequence of
realisations r = 0 .. R-1, each

    [transient_periods periods, discarded] [periods_per_realisation periods, used],

with a new phase realisation of all n_in inputs at each realisation boundary. For each realisation and
excited line the estimator keeps the running mean and the running scatter (Welford) of the stacked DFT
vector Z = [U; Y] (n_in + n_out) over the periods: a per-line memory of R (n_ch + n_ch^2) complex
numbers, independent of the record length.

At the end, per line, with U = [U^(1) .. U^(R)] (n_in x R) and Y (n_out x R) the period means:

* ``H = Y U^+`` (``U^+`` the pseudo-inverse, ``H = Y U^-1`` for R = n_in): least squares over the
  realisations;
* noise: the period scatter gives the covariance C_r of the mean Z^(r) (sample covariance / P); the
  output error N_r = dY_r - H dU_r has covariance [-H I] C_r [-H I]^H, so with W = U^+ (R x n_in)

      var H[o, i] = sum_r |W[r, i]|^2 ([-H I] C_r [-H I]^H)[o, o];

  input noise (the reconstructed casing accelerations are measured signals) is included;
* total = noise + nonlinear distortion, for R > n_in: the residual E = Y - H U has R - n_in degrees of
  freedom, and because each random-phase realisation draws new stochastic nonlinear distortions, its
  scatter measures both,

      var_total H[o, i] = sum_r |E[o, r]|^2 / (R - n_in) * sum_r |W[r, i]|^2.

  The nonlinear distortion level is then ``sqrt(max(sigma_total^2 - sigma_noise^2, 0))``. With
  R = n_in, ``sigma_total`` is NaN (no degree of freedom left).

The DFT convention is ``X(k) = (1/N) sum_n x[n] exp(-2 pi j k n / N)`` (``rfft / N``); only ratios
matter for H. Results do not depend on how the samples are split into blocks (every period is
transformed on its own and the accumulators are updated period by period, in order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft

from estimator.multisine import _check_bins


@dataclass(frozen=True)
class PeriodicFrfParams:
    """Schedule of the periodic broadband run.

    Parameters
    ----------
    n_realisations : int
        Phase realisations R, run back to back [-]; at least n_in (checked by the estimator).
    transient_periods : int
        Periods discarded at the start of every realisation (the transient after a phase change) [-].
        The tube's slowest mode, 42 Hz at zeta = 0.001, decays by e^-1 in 1/(zeta omega) = 3.8 s: choose
        transient_periods * N / fs so that exp(-zeta omega T_tr) is below the noise level.
    periods_per_realisation : int
        Periods used per realisation P [-]; at least 2 for the noise estimate from the period scatter.
    """

    n_realisations: int
    transient_periods: int
    periods_per_realisation: int

    def __post_init__(self) -> None:
        if not (isinstance(self.n_realisations, int) and self.n_realisations >= 1):
            raise ValueError(f"n_realisations must be a positive integer, got {self.n_realisations!r}")
        if not (isinstance(self.transient_periods, int) and self.transient_periods >= 0):
            raise ValueError(f"transient_periods must be a non-negative integer, got {self.transient_periods!r}")
        if not (isinstance(self.periods_per_realisation, int) and self.periods_per_realisation >= 2):
            raise ValueError(f"periods_per_realisation must be an integer >= 2 (the noise estimate needs "
                             f"the period scatter), got {self.periods_per_realisation!r}")

    @property
    def periods_per_block(self) -> int:
        """Periods per realisation including the discarded transient."""
        return self.transient_periods + self.periods_per_realisation

    @property
    def total_periods(self) -> int:
        """Periods in the whole run."""
        return self.n_realisations * self.periods_per_block


@dataclass(frozen=True, eq=False)
class PeriodicFrf:
    """A MIMO FRF at the excited lines with its noise and total (noise + nonlinear) uncertainty.

    Attributes
    ----------
    f_hz : ndarray, shape (n_lines,)
        Excited line frequencies ``k fs / N`` [Hz].
    H : ndarray, shape (n_out, n_in, n_lines), complex
        FRF from input i to output o [unit_o / unit_i].
    sigma_noise : ndarray, shape (n_out, n_in, n_lines)
        Standard deviation of H from the period-to-period scatter (measurement noise) [unit_o / unit_i].
    sigma_total : ndarray, shape (n_out, n_in, n_lines)
        Standard deviation of H from the realisation-to-realisation scatter (noise + stochastic nonlinear
        distortion) [unit_o / unit_i]; NaN when R = n_in.
    u_rms : ndarray, shape (n_in,)
        RMS of each input over the excited lines, ``sqrt(mean_r sum_k 2 |U_i^(r)(k)|^2)`` [unit_i]: the
        applied level, used to compare participations of inputs with different units.
    n_periods : int
        Periods used per realisation (after the transient).
    n_realisations : int
        Realisations used.
    condition : ndarray, shape (n_lines,)
        Condition number of the realisation matrix U per line [-] (large: inputs do not separate).
    """

    f_hz: np.ndarray
    H: np.ndarray
    sigma_noise: np.ndarray
    sigma_total: np.ndarray
    u_rms: np.ndarray
    n_periods: int
    n_realisations: int
    condition: np.ndarray

    @property
    def sigma_nonlinear(self) -> np.ndarray:
        """Level of the stochastic nonlinear distortion on H [unit_o / unit_i] (NaN when R = n_in)."""
        return np.sqrt(np.maximum(self.sigma_total**2 - self.sigma_noise**2, 0.0))


class PeriodicFrfEstimator:
    """Streaming estimator of a MIMO FRF from a periodic multi-sine run (see the module docstring).

    ``process`` takes blocks of any length; only the unfinished period (fewer than N samples per
    channel) and the per-line accumulators are kept. Samples after the last scheduled period are
    ignored.

    Parameters
    ----------
    params : PeriodicFrfParams
        Realisations, transient and used periods.
    fs_hz : float
        Sample rate [Hz].
    period_samples : int
        Period N [samples].
    excited_bins : ndarray of int, shape (n_lines,)
        DFT bins k of the excited lines (``0 < k < N/2``).
    n_in, n_out : int
        Numbers of inputs (e.g. the six casing accelerations of Eq. 30) and outputs (y_act, y_cor,
        s1, s2).
    """

    def __init__(self, params: PeriodicFrfParams, fs_hz: float, period_samples: int,
                 excited_bins: np.ndarray, n_in: int, n_out: int) -> None:
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive and finite, got {fs_hz!r}")
        for name, value in (("n_in", n_in), ("n_out", n_out)):
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if params.n_realisations < n_in:
            raise ValueError(f"n_realisations ({params.n_realisations}) must be at least n_in ({n_in}) "
                             f"for the inputs to separate")
        self.params = params
        self.fs_hz = float(fs_hz)
        self.period_samples = int(period_samples)
        self.bins = _check_bins(excited_bins, period_samples)
        self.n_in, self.n_out = n_in, n_out
        n_ch, n_lines, n_r = n_in + n_out, self.bins.size, params.n_realisations
        self._buf = np.empty((n_ch, self.period_samples))
        self._mean = np.zeros((n_r, n_lines, n_ch), dtype=complex)
        self._m2 = np.zeros((n_r, n_lines, n_ch, n_ch), dtype=complex)
        self.reset()

    def reset(self) -> None:
        """Forget all data: the next sample is the first of realisation 0."""
        self._n_buf = 0
        self._period = 0  # periods completed since the start, transients included
        self._mean[...] = 0.0
        self._m2[...] = 0.0

    @property
    def periods_done(self) -> int:
        """Periods completed so far (transients included)."""
        return self._period

    @property
    def complete(self) -> bool:
        """Whether every scheduled period has been seen."""
        return self._period >= self.params.total_periods

    def process(self, u_block: np.ndarray, y_block: np.ndarray) -> None:
        """Add the next samples.

        Parameters
        ----------
        u_block : ndarray, shape (n_in, n_samples)
            Inputs [unit_i], any n_samples >= 0.
        y_block : ndarray, shape (n_out, n_samples)
            Outputs [unit_o], as many samples as ``u_block``.
        """
        u, y = np.asarray(u_block, dtype=float), np.asarray(y_block, dtype=float)
        if u.ndim != 2 or u.shape[0] != self.n_in:
            raise ValueError(f"u_block must have shape ({self.n_in}, n_samples), got {u.shape}")
        if y.ndim != 2 or y.shape[0] != self.n_out or y.shape[1] != u.shape[1]:
            raise ValueError(f"y_block must have shape ({self.n_out}, {u.shape[1]}), got {y.shape}")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
            raise ValueError("blocks contain NaN or inf")
        if self.complete:
            return
        x = np.concatenate([u, y], axis=0)
        n = self.period_samples
        if self._n_buf + x.shape[1] < n:
            self._buf[:, self._n_buf:self._n_buf + x.shape[1]] = x
            self._n_buf += x.shape[1]
            return
        data = np.concatenate([self._buf[:, :self._n_buf], x], axis=1) if self._n_buf else x
        n_per = data.shape[1] // n
        n_per = min(n_per, self.params.total_periods - self._period)
        if n_per:
            frames = data[:, :n_per * n].reshape(data.shape[0], n_per, n)
            spec = fft.rfft(frames, axis=-1)[..., self.bins] / n  # (n_ch, n_per, n_lines)
            for p in range(n_per):
                self._add_period(spec[:, p].T)
        rest = data[:, n_per * n:]
        if self.complete:
            self._n_buf = 0
            return
        self._buf[:, :rest.shape[1]] = rest
        self._n_buf = rest.shape[1]

    def _add_period(self, z: np.ndarray) -> None:
        """Welford update of realisation r's per-line mean and scatter with one period z (n_lines, n_ch)."""
        r, q = divmod(self._period, self.params.periods_per_block)
        self._period += 1
        j = q - self.params.transient_periods  # index of this period among the used ones
        if j < 0:
            return
        mean = self._mean[r]
        d_old = z - mean
        mean += d_old / (j + 1)
        self._m2[r] += d_old[:, :, None] * np.conj(z - mean)[:, None, :]

    def result(self) -> PeriodicFrf:
        """H and its uncertainties from the complete run."""
        if not self.complete:
            raise ValueError(f"the run is incomplete: {self._period} of {self.params.total_periods} periods")
        n_in, n_r, n_p = self.n_in, self.params.n_realisations, self.params.periods_per_realisation
        u = np.transpose(self._mean[:, :, :n_in], (1, 2, 0))  # (n_lines, n_in, R)
        y = np.transpose(self._mean[:, :, n_in:], (1, 2, 0))  # (n_lines, n_out, R)
        w = np.linalg.pinv(u)  # (n_lines, R, n_in)
        h = y @ w  # (n_lines, n_out, n_in)
        s = np.linalg.svd(u, compute_uv=False)
        cond = s[:, 0] / s[:, -1]
        w2 = np.abs(w) ** 2  # (n_lines, R, n_in)
        # covariance of each realisation's mean: sample covariance / P
        cov = self._m2 / ((n_p - 1) * n_p)  # (R, n_lines, n_ch, n_ch), entries E[dz_a conj(dz_b)]
        g = np.concatenate([-h, np.broadcast_to(np.eye(self.n_out), h.shape[:1] + (self.n_out,) * 2)], axis=2)
        # var of the output error of realisation r: diag(G C_r G^H), shape (R, n_lines, n_out)
        var_n = np.einsum("kab,rkbc,kac->rka", g, cov, np.conj(g)).real
        var_h = np.einsum("rko,kri->kio", var_n, w2)  # (n_lines, n_in, n_out)
        sigma_noise = np.sqrt(np.maximum(var_h, 0.0)).transpose(2, 1, 0)
        if n_r > n_in:
            e = y - h @ u  # (n_lines, n_out, R)
            s2 = np.sum(np.abs(e) ** 2, axis=2) / (n_r - n_in)  # (n_lines, n_out)
            sigma_total = np.sqrt(s2[:, :, None] * np.sum(w2, axis=1)[:, None, :]).transpose(1, 2, 0)
        else:
            sigma_total = np.full_like(sigma_noise, np.nan)
        u_rms = np.sqrt(np.mean(np.sum(2.0 * np.abs(u) ** 2, axis=0), axis=1))
        return PeriodicFrf(
            f_hz=self.bins * self.fs_hz / self.period_samples,
            H=h.transpose(1, 2, 0),
            sigma_noise=sigma_noise,
            sigma_total=sigma_total,
            u_rms=u_rms,
            n_periods=n_p,
            n_realisations=n_r,
            condition=cond,
        )
