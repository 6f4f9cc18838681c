"""Resonance identification from measured transfer functions (Table 1, "Experiment" column).

Each resonance is fitted locally, on the bins within a few hertz of its peak, by one pole pair shared by
all given transfer functions plus a straight-line background per transfer function (the other modes):

    H_h(f) = c_h Phi(f; p) + conj(c_h) Phibar(f; p) + B_h + C_h (f - f_c),
    p = -zeta omega_n + j omega_n sqrt(1 - zeta^2),  omega_n = 2 pi f_n,

with complex c_h, B_h, C_h. For fixed (f_n, zeta) the model is linear in the coefficients, which are
eliminated by linear least squares (variable projection); the two nonlinear parameters are started by a
grid search around the peak and refined with ``scipy.optimize.least_squares``. This replaces the
classical Levy / rational-fraction-polynomial start: it is as cheap for one pole and cannot produce a
spurious pole.

Window leakage. The tube's modes are lightly damped (zeta ~ 0.002: a 0.16 Hz half-power band at 40 Hz),
much narrower than the ~1 Hz resolution of a 24 000-point Hann window, so a Welch H1 estimate does not
sample the true FRF: for an input spectrum that is smooth over the window's resolution,

    E[H1](f) = sum_{m=0}^{L-1} rho[m] h[m] exp(-j 2 pi f m / fs),  rho[m] = r_w[m] / r_w[0],

where h[m] is the impulse response and r_w the window's autocorrelation: the estimate is the FRF of the
impulse response tapered to one segment length (a smoothed, lower and wider peak). Two pole models:

* ``leakage=None``: Phi = 1 / (j 2 pi f - p), the true FRF of a mode (for exactly sampled FRFs);
* ``leakage=WindowLeakage(...)``: Phi = dt sum_m rho[m] exp(m (p - j 2 pi f) dt), the expected Welch
  estimate of a mode of the sampled system (evaluated in closed form for the symmetric Hann window),
  which recovers the true f_n and zeta from the smoothed estimate.

Both models locate f_n of an isolated mode to a small fraction of a bin; only the leakage model gives the
damping ratio (the plain fit returns roughly the window's resolution instead).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from estimator import frf
from estimator.welch import CrossSpectrum
from paramdoc import documented, param

#: Search domain of the damping ratio [-] (a numerical bound of the fit, not a physical parameter).
ZETA_BOUNDS = (1e-5, 0.3)
#: Start grid: natural frequencies within this many bin spacings of the peak bin ...
GRID_HALF_WIDTH_BINS = 1.5
GRID_FREQUENCIES = 31
#: ... and damping ratios on a log grid (covers the tube's ~0.002 and the window's ~0.01-0.02 at 40 Hz).
GRID_ZETA = np.geomspace(1e-4, 0.1, 13)
#: Tolerances of the nonlinear refinement (relative, on f_n and ln zeta).
REFINE_TOL = 1e-12
#: Standard errors below this fraction of max |H| (e.g. coherence 1 in noise-free data) are raised to it,
#: so that no bin gets an infinite weight.
SIGMA_FLOOR = 1e-6


@documented
@dataclass(frozen=True)
class IdentificationParams:
    """Resonance identification: local one-pole-pair fits around each resonance of measured transfer functions."""

    half_width_hz: float = param(
        5.0, "Hz",
        "Fit band: bins within this distance of the peak (shrunk to half the distance to a neighbouring "
        "peak). 5 Hz spans ~14 bins at 0.73 Hz; wider bands pin the frequency better as long as the line "
        "background holds (183/193 Hz are 10 Hz apart).",
    )
    min_bins: int = param(7, "-", "Fewest bins a fit band may hold; fewer raise ValueError.")
    prominence_db: float = param(
        6.0, "dB",
        "Automatic peak picking (when no search bands are given): minimum prominence of a peak of the "
        "combined magnitude |H| (183/193 Hz dip ~9 dB).",
    )
    min_peak_distance_hz: float = param(3.0, "Hz", "Automatic peak picking: minimum distance between picked peaks.")
    f_min_hz: float = param(
        30.0, "Hz",
        "Automatic peak picking: lower end of the search range, above the platform's ~22 Hz suspension "
        "modes (Section 4.1).",
    )
    f_max_hz: float = param(
        550.0, "Hz",
        "Automatic peak picking: upper end of the search range, the multi-sine's 550 Hz (the tube's 8th "
        "mode is at 500 Hz, Table 1).",
    )
    max_frequency_std_bins: float = param(
        0.2, "-",
        "Automatic peak picking: a fit whose formal frequency uncertainty exceeds this many bin spacings is "
        "a noise peak and is dropped (trials: resonances 0.02-0.06 bins, noise peaks in low-coherence "
        "regions ~0.5 bins).",
    )
    leakage_correction: bool = param(
        True, "",
        "Model the Hann window's smoothing of the lightly damped peaks (fit the expected Welch estimate of "
        "a mode; needs the Welch settings); valid for random or dense excitation. false fits the bare mode "
        "shape (use for exactly sampled FRFs).",
    )
    def __post_init__(self) -> None:
        for name in ("half_width_hz", "prominence_db", "min_peak_distance_hz", "f_max_hz",
                     "max_frequency_std_bins"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if not (np.isfinite(self.f_min_hz) and 0 <= self.f_min_hz < self.f_max_hz):
            raise ValueError(f"f_min_hz must be in [0, f_max_hz = {self.f_max_hz}), got {self.f_min_hz!r}")
        if not (isinstance(self.min_bins, int) and self.min_bins >= 5):
            raise ValueError(f"min_bins must be an integer >= 5 (the local model has 8 real unknowns per "
                             f"FRF, 5 complex bins give 10 equations), got {self.min_bins!r}")
        if not isinstance(self.leakage_correction, bool):
            raise ValueError(f"leakage_correction must be a bool, got {self.leakage_correction!r}")


@dataclass(frozen=True)
class ModeEstimate:
    """One identified resonance.

    Attributes
    ----------
    frequency_hz : float
        Undamped natural frequency f_n = |p| / (2 pi) [Hz].
    damping_ratio : float
        Modal damping ratio zeta [-] (with ``leakage_corrected=False`` an upper bound, dominated by the
        window's resolution when the true half-power band is narrower than a bin).
    frequency_std_hz, damping_std : float
        Formal 1-sigma uncertainties from the fit's Jacobian and residual (adjacent Welch bins are
        correlated, so these are optimistic by a factor of order 1-2).
    residual : float
        Relative misfit ``||W (H - model)|| / ||W H||`` over the band, with the fit's weights W [-].
    band_hz : tuple of float
        Lowest and highest frequency of the bins used [Hz].
    n_bins : int
        Number of bins used.
    peak_hz : float
        Frequency of the bin with the largest (combined) magnitude [Hz].
    leakage_corrected : bool
        Whether the window-leakage model was fitted.
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_std: float
    residual: float
    band_hz: tuple[float, float]
    n_bins: int
    peak_hz: float
    leakage_corrected: bool


class WindowLeakage:
    """The expected Welch estimate of a single pole, for a symmetric Hann window of L samples.

    ``phi(d)`` returns ``sum_{m=0}^{L-1} rho[m] exp(m d)`` with ``rho = r_w / r_w[0]`` the normalised
    autocorrelation of the window and ``d = (p - j omega) dt`` (Re d < 0), in closed form: the window is
    a sum of three complex exponentials, so the double sum over lag and time is a sum of nine divided
    differences of geometric series.

    Parameters
    ----------
    segment_length : int
        Window length L [samples].
    fs_hz : float
        Sample rate [Hz].
    """

    def __init__(self, segment_length: int, fs_hz: float) -> None:
        if not (isinstance(segment_length, int) and segment_length >= 3):
            raise ValueError(f"segment_length must be an integer >= 3, got {segment_length!r}")
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz!r}")
        self.segment_length = segment_length
        self.fs_hz = float(fs_hz)
        L = segment_length
        theta = 2 * np.pi / (L - 1)
        # w[n] = 0.5 - 0.5 cos(theta n) = sum_a c_a exp(j theta_a n)
        self._terms = []
        for ca, ta in ((0.5, 0.0), (-0.25, theta), (-0.25, -theta)):
            for cb, tb in ((0.5, 0.0), (-0.25, theta), (-0.25, -theta)):
                beta = 1j * (ta + tb)
                self._terms.append((ca * cb, ta, tb, np.exp(beta), self._geometric(np.array([beta]))[0]))
        w = signal.windows.hann(L, sym=True)
        self._r0 = float(np.dot(w, w))

    @classmethod
    def from_spectrum(cls, cs: CrossSpectrum) -> WindowLeakage:
        """The leakage model of the window and sample rate a :class:`CrossSpectrum` was estimated with."""
        return cls(cs.params.segment_length, cs.fs_hz)

    def _geometric(self, a: np.ndarray) -> np.ndarray:
        """F(a) = sum_{k=1}^{L} exp(k a) (L at a = 0)."""
        out = np.full(a.shape, float(self.segment_length), dtype=complex)
        nz = a != 0
        an = a[nz]
        out[nz] = np.exp(an) * np.expm1(self.segment_length * an) / np.expm1(an)
        return out

    def phi(self, d: np.ndarray) -> np.ndarray:
        """sum_{m=0}^{L-1} rho[m] exp(m d) for complex ``d`` with negative real part."""
        d = np.asarray(d, dtype=complex)
        total = np.zeros(d.shape, dtype=complex)
        for cc, ta, tb, e_beta, f_beta in self._terms:
            # sum over m + n <= L-1 of x^m y^n = (F(x) - F(y)) / (x - y), x = e^(d + j tb), y = e^(j(ta + tb))
            total += cc * (self._geometric(d + 1j * tb) - f_beta) / (e_beta * np.expm1(d - 1j * ta))
        return total / self._r0


class _BandFit:
    """Variable-projection fit of one pole pair (+ line background per FRF) on one band.

    The residual of every FRF is weighted by ``1 / sigma`` (its standard error), or, without ``sigma``,
    by ``1 / max |H|`` over the band, so that each FRF counts equally.
    """

    def __init__(self, f_hz: np.ndarray, h: np.ndarray, sigma: np.ndarray | None,
                 leakage: WindowLeakage | None) -> None:
        self.omega = 2 * np.pi * f_hz
        if sigma is None:
            scale = np.max(np.abs(h), axis=1, keepdims=True)
            scale[scale == 0] = 1.0
            weight = np.broadcast_to(1.0 / scale, h.shape)
        else:
            floor = SIGMA_FLOOR * np.max(np.abs(h), axis=1, keepdims=True)
            weight = 1.0 / np.maximum(sigma, np.maximum(floor, np.finfo(float).tiny))
        self.weight = np.concatenate([weight, weight], axis=1)  # (n_h, 2 nb), real and imaginary rows
        self.b = np.concatenate([h.real, h.imag], axis=1) * self.weight  # (n_h, 2 nb)
        self.leakage = leakage
        self.x = (f_hz - f_hz.mean()) / max(np.ptp(f_hz), np.finfo(float).tiny)

    def _phi(self, p: np.ndarray) -> np.ndarray:
        """Pole shape Phi(f; p) for poles ``p`` (G,), shape (G, nb)."""
        s = 1j * self.omega[None, :]
        if self.leakage is None:
            return 1.0 / (s - p[:, None])
        dt = 1.0 / self.leakage.fs_hz
        return dt * self.leakage.phi((p[:, None] - s) * dt)

    def residuals(self, f_n_hz: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """Weighted residuals after eliminating the linear coefficients, shape (G, n_h * 2 nb)."""
        omega = 2 * np.pi * np.asarray(f_n_hz, dtype=float)
        zeta = np.asarray(zeta, dtype=float)
        p = -zeta * omega + 1j * omega * np.sqrt(1.0 - zeta**2)
        phi, phibar = self._phi(p), self._phi(np.conj(p))
        phi_scale = 1.0 / np.max(np.abs(phi), axis=1, keepdims=True)
        one = np.ones_like(phi)
        xx = np.broadcast_to(self.x + 0j, phi.shape)
        cols = np.stack([(phi + phibar) * phi_scale, 1j * (phi - phibar) * phi_scale,
                         one, 1j * one, xx, 1j * xx], axis=2)  # (G, nb, 6)
        a = np.concatenate([cols.real, cols.imag], axis=1)  # (G, 2 nb, 6)
        out = []
        for wk, bk in zip(self.weight, self.b, strict=True):
            q, _ = np.linalg.qr(a * wk[None, :, None])
            out.append(bk[None, :] - np.einsum("gij,gj->gi", q, np.einsum("gij,i->gj", q, bk)))
        return np.concatenate(out, axis=1)


def fit_mode(
    f_hz: np.ndarray,
    h: np.ndarray,
    band_hz: tuple[float, float],
    min_bins: int,
    leakage: WindowLeakage | None = None,
    sigma: np.ndarray | None = None,
) -> ModeEstimate:
    """Fit one resonance to the bins of ``h`` within ``band_hz``.

    Parameters
    ----------
    f_hz : ndarray, shape (nf,)
        Frequencies [Hz], increasing.
    h : ndarray, shape (nf,) or (n_h, nf), complex
        One or several transfer functions sharing the resonance.
    band_hz : (float, float)
        Lowest and highest frequency of the bins to fit [Hz].
    min_bins : int
        Minimum number of bins; fewer raise ``ValueError``.
    leakage : WindowLeakage or None
        Fit the expected Welch estimate (see the module docstring) instead of the bare mode.
    sigma : ndarray like ``h``, optional
        Standard error of each bin of ``h`` (e.g. :func:`estimator.frf.h1_standard_error`), used as
        inverse weights; without it each FRF is weighted by 1 / max |H| over the band.
    """
    f, hh = _check(f_hz, h)
    ss = None if sigma is None else _check_sigma(sigma, hh.shape)
    lo, hi = band_hz
    sel = (f >= lo) & (f <= hi) & np.all(np.isfinite(hh), axis=0)
    if ss is not None:
        sel &= np.all(np.isfinite(ss), axis=0)
    n_bins = int(np.count_nonzero(sel))
    if n_bins < min_bins:
        raise ValueError(f"band {lo:.3f}-{hi:.3f} Hz holds {n_bins} usable bins, fewer than min_bins = {min_bins}")
    fb, hb = f[sel], hh[:, sel]
    fit = _BandFit(fb, hb, None if ss is None else ss[:, sel], leakage)
    peak = float(fb[np.argmax(combined_magnitude(hb))])
    df = float(np.median(np.diff(fb)))
    # start: grid search of the projected residual around the peak bin
    grid_f, grid_z = np.meshgrid(
        peak + df * np.linspace(-GRID_HALF_WIDTH_BINS, GRID_HALF_WIDTH_BINS, GRID_FREQUENCIES), GRID_ZETA)
    cost = np.sum(fit.residuals(grid_f.ravel(), grid_z.ravel()) ** 2, axis=1)
    g = int(np.argmin(cost))
    # refine (f_n, ln zeta); f_n is scaled by the bin spacing so both unknowns are O(1)
    lb = np.array([(lo - peak) / df, np.log(ZETA_BOUNDS[0])])
    ub = np.array([(hi - peak) / df, np.log(ZETA_BOUNDS[1])])
    x0 = np.clip([(grid_f.ravel()[g] - peak) / df, np.log(grid_z.ravel()[g])], lb, ub)

    def fun(x: np.ndarray) -> np.ndarray:
        return fit.residuals(np.array([peak + x[0] * df]), np.array([np.exp(x[1])]))[0]

    sol = optimize.least_squares(fun, x0, bounds=(lb, ub), xtol=REFINE_TOL, ftol=REFINE_TOL, gtol=REFINE_TOL)
    fn, zeta = peak + sol.x[0] * df, float(np.exp(sol.x[1]))
    r = sol.fun
    dof = max(r.size - (2 + 6 * hh.shape[0]), 1)
    s2 = float(np.sum(r**2)) / dof
    try:
        cov = s2 * np.linalg.inv(sol.jac.T @ sol.jac)
        f_std, lnz_std = (float(np.sqrt(max(c, 0.0))) for c in np.diag(cov))
    except np.linalg.LinAlgError:
        f_std, lnz_std = np.inf, np.inf
    return ModeEstimate(
        frequency_hz=float(fn),
        damping_ratio=zeta,
        frequency_std_hz=f_std * df,
        damping_std=zeta * lnz_std,
        residual=float(np.sqrt(np.sum(r**2) / np.sum(fit.b**2))),
        band_hz=(float(fb[0]), float(fb[-1])),
        n_bins=n_bins,
        peak_hz=peak,
        leakage_corrected=leakage is not None,
    )


def _check_sigma(sigma: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    ss = np.atleast_2d(np.asarray(sigma, dtype=float))
    if ss.shape != shape:
        raise ValueError(f"sigma must have the shape of h {shape}, got {np.shape(sigma)}")
    if np.any(ss < 0):
        raise ValueError("sigma must be non-negative")
    return ss


def _check(f_hz: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(f_hz, dtype=float)
    hh = np.atleast_2d(np.asarray(h, dtype=complex))
    if f.ndim != 1 or f.size < 2 or not np.all(np.diff(f) > 0):
        raise ValueError("f_hz must be a 1-D increasing array of at least two frequencies")
    if hh.ndim != 2 or hh.shape[1] != f.size:
        raise ValueError(f"h must have shape ({f.size},) or (n_h, {f.size}), got {np.shape(h)}")
    return f, hh


def combined_magnitude(h: np.ndarray) -> np.ndarray:
    """sum_h |H_h|^2 / max |H_h|^2: each transfer function weighted equally [-]."""
    hh = np.atleast_2d(np.asarray(h, dtype=complex))
    p = np.abs(hh) ** 2
    peak = np.nanmax(p, axis=1, keepdims=True)
    peak[~(peak > 0)] = 1.0
    return np.nansum(p / peak, axis=0)


def find_peaks(f_hz: np.ndarray, h: np.ndarray, params: IdentificationParams) -> np.ndarray:
    """Frequencies [Hz] of the resonance peaks of ``h`` (one or several FRFs) in [f_min_hz, f_max_hz].

    A peak of the combined magnitude (see :func:`combined_magnitude`) counts if its prominence is at
    least ``prominence_db`` and it is at least ``min_peak_distance_hz`` from a higher peak.
    """
    f, hh = _check(f_hz, h)
    level_db = 10 * np.log10(np.maximum(combined_magnitude(hh), np.finfo(float).tiny))
    sel = np.flatnonzero((f >= params.f_min_hz) & (f <= params.f_max_hz))
    if sel.size < 3:
        return np.empty(0)
    df = float(np.median(np.diff(f)))
    idx, _ = signal.find_peaks(level_db[sel], prominence=params.prominence_db,
                               distance=max(1.0, params.min_peak_distance_hz / df))
    return f[sel[idx]]


def identify_modes(
    f_hz: np.ndarray,
    h: np.ndarray,
    params: IdentificationParams,
    bands: Sequence[tuple[float, float]] | None = None,
    leakage: WindowLeakage | None = None,
    sigma: np.ndarray | None = None,
) -> list[ModeEstimate]:
    """Identify the resonances of one or several measured transfer functions.

    Parameters
    ----------
    f_hz : ndarray, shape (nf,)
        Frequencies [Hz].
    h : ndarray, shape (nf,) or (n_h, nf), complex
        Transfer functions (e.g. H1 estimates); each resonance is fitted jointly on all of them.
    params : IdentificationParams
        Band width, minimum bins, peak-picking thresholds, leakage switch.
    bands : sequence of (float, float), optional
        Search bands [Hz], one per resonance: the peak is the highest bin of each band, and every band
        gives a result. Without bands the peaks are picked automatically (:func:`find_peaks`) and fits
        with a frequency uncertainty above ``max_frequency_std_bins`` are dropped as noise peaks.
    leakage : WindowLeakage, optional
        The Welch window the FRFs were estimated with; required when ``params.leakage_correction``.
    sigma : ndarray like ``h``, optional
        Standard errors of ``h``, the inverse fit weights (see :func:`fit_mode`).

    Returns
    -------
    list of ModeEstimate
        In order of frequency.
    """
    f, hh = _check(f_hz, h)
    if params.leakage_correction and leakage is None:
        raise ValueError("leakage_correction is on but no WindowLeakage (the Welch window) was given")
    model = leakage if params.leakage_correction else None
    if bands is None:
        peaks = find_peaks(f, hh, params)
    else:
        level = combined_magnitude(hh)
        found = []
        for lo, hi in bands:
            sel = np.flatnonzero((f >= lo) & (f <= hi) & np.isfinite(level))
            if sel.size == 0:
                raise ValueError(f"search band {lo}-{hi} Hz contains no frequency bin")
            found.append(f[sel[np.argmax(level[sel])]])
        peaks = np.sort(np.asarray(found, dtype=float))
    df = float(np.median(np.diff(f)))
    modes = []
    for k, pk in enumerate(peaks):
        gaps = np.abs(np.delete(peaks, k) - pk)
        half = min(params.half_width_hz, 0.5 * float(gaps.min())) if gaps.size else params.half_width_hz
        try:
            mode = fit_mode(f, hh, (pk - half, pk + half), params.min_bins, model, sigma)
        except ValueError:
            if bands is not None:
                raise
            continue  # an automatic pick crowded by its neighbours: too few bins to be a resolved mode
        if bands is None and not mode.frequency_std_hz <= params.max_frequency_std_bins * df:
            continue
        modes.append(mode)
    return modes


def identify_from_spectrum(
    cs: CrossSpectrum,
    pairs: Sequence[tuple[str, str]],
    params: IdentificationParams,
    bands: Sequence[tuple[float, float]] | None = None,
) -> list[ModeEstimate]:
    """Identify resonances from the H1 estimates of the (input, output) channel ``pairs`` of ``cs``.

    Each bin is weighted by the H1 estimate's standard error (from the coherence), and the window's
    leakage is modelled when ``params.leakage_correction`` is on.
    """
    if not pairs:
        raise ValueError("pairs must name at least one (input, output) channel pair")
    h = np.stack([frf.h1(cs, x, y) for x, y in pairs])
    sigma = np.stack([frf.h1_standard_error(cs, x, y) for x, y in pairs])
    return identify_modes(cs.f_hz, h, params, bands, WindowLeakage.from_spectrum(cs), sigma)
