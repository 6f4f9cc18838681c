"""Site assessment from a measured casing-acceleration cross-spectrum: Eq. 29 budget, VC class, error over time.

The paper's closing use of its model: "the suitability of a certain location for the placement of a CMFM
can be determined". Given the six casing accelerations a0 measured at a site (their Welch 6x6
cross-spectral matrix, :mod:`estimator.welch`), this module gives

* :class:`Eq29Operator`: Eq. 29 with the *full* cross-spectrum as one linear functional of the PSD,
  sigma^2 = Re sum_k sum_ij K_ij[k] Phi_ij[k]. K is :func:`estimator.rms_error.rms_phase_error`'s
  computation (fine grid, linear interpolation of the PSD, trapezoid) folded onto the PSD's own bins, so
  evaluating a new spectrum on the same grid (one value per time window) costs one dot product;
* :func:`error_budget`: the variance per direction (auto terms) and cross terms per 1/3-octave band;
* :func:`vc_class_per_band`: the strictest VC curve the site meets in each 1/3-octave band;
* :func:`windowed_summary`: the 95th percentile and the worst of per-window RMS errors (sites are not
  stationary).

1/3-octave bands are base-10 (IEC 61260): centres 1000 Hz x 10^(k/10), edges at centre x 10^(+-1/20); the
VC velocities use :func:`estimator.vibration_criteria.band_velocity_rms` (edges centre x 2^(+-1/6), as the
curves' conversion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid

from estimator.rms_error import PhaseErrorParams, PhaseErrorResult, integration_grid
from estimator.transmissibility import CasingTransfer, demodulation_weight, drive_frequency_hz
from estimator.vibration_criteria import VC_CURVES, band_velocity_rms, vc_velocity_rms
from meter.lowpass import LowPassParams
from meter.modal import ModalModel
from paramdoc import documented, param

#: Fine-grid points folded onto the PSD bins at a time (bounds the operator's working memory to ~12 MB).
GRID_CHUNK = 20000


@documented
@dataclass(frozen=True)
class SiteParams:
    """Site assessment from recordings (``bench site``, ``[site.analysis]``)."""

    f_min_hz: float = param(
        1.0, "Hz",
        "Lowest frequency analysed (Eq. 29 integral, 1/3-octave bands); the record must hold at least "
        "min_averages Welch segments of max(segment_s, 2 / f_min_hz).",
    )
    f_max_hz: float = param(
        1000.0, "Hz",
        "Highest frequency analysed; the recording's Nyquist frequency must lie above it (the drive mode is "
        "at 87 Hz, the model's highest mode at 525 Hz).",
    )
    segment_s: float = param(
        1.0, "s",
        "Welch segment length (the paper's 24k-point window at 24 kHz); nfft is the next power of two.",
    )
    overlap_fraction: float = param(0.5, "-", "Welch segment overlap, in [0, 1).")
    min_averages: int = param(8, "-", "Fewest Welch segments a record (and a time window) must hold.")
    window_s: float = param(
        60.0, "s", "Length of one time window of the error-over-time series (one Eq. 29 value per window)."
    )
    windows_from_s: float = param(
        180.0, "s", "Records at least this long get the error-over-time series (sites are not stationary)."
    )
    percentile: float = param(95.0, "%", "Percentile of the per-window RMS errors reported.")

    def __post_init__(self) -> None:
        for name in ("f_min_hz", "f_max_hz", "segment_s", "window_s", "windows_from_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v!r}")
        if self.f_max_hz <= self.f_min_hz:
            raise ValueError(f"f_max_hz ({self.f_max_hz}) must exceed f_min_hz ({self.f_min_hz})")
        if not (0.0 <= self.overlap_fraction < 1.0):
            raise ValueError(f"overlap_fraction must be in [0, 1), got {self.overlap_fraction!r}")
        if not (isinstance(self.min_averages, int) and self.min_averages >= 1):
            raise ValueError(f"min_averages must be an integer >= 1, got {self.min_averages!r}")
        if not (0.0 < self.percentile <= 100.0):
            raise ValueError(f"percentile must be in (0, 100], got {self.percentile!r}")

    def segment_samples(self, fs_hz: float) -> int:
        """Welch segment length [samples] at ``fs_hz``: max(segment_s, 2 / f_min_hz) seconds."""
        return int(round(max(self.segment_s, 2.0 / self.f_min_hz) * fs_hz))

    def min_record_s(self, fs_hz: float) -> float:
        """Shortest record [s] that gives ``min_averages`` segments at ``fs_hz``."""
        seg = self.segment_samples(fs_hz)
        hop = seg - int(np.floor(self.overlap_fraction * seg))
        return (seg + (self.min_averages - 1) * hop) / fs_hz


# ---------------------------------------------------------------------------------------------- bands
def third_octave_bands(f_lo_hz: float, f_hi_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Base-10 1/3-octave bands (IEC 61260) whose exact centres lie in [f_lo, f_hi] [Hz].

    Returns
    -------
    centres : (nb,) array
        Exact centres 1000 x 10^(k/10) [Hz] (nominal 1, 1.25, 1.6, 2, ...).
    edges : (nb + 1,) array
        Band edges centre x 10^(-1/20) ... last centre x 10^(1/20) [Hz]; adjacent bands share an edge.
    """
    if not (0 < f_lo_hz < f_hi_hz and np.isfinite(f_hi_hz)):
        raise ValueError(f"need 0 < f_lo < f_hi, got {f_lo_hz}, {f_hi_hz}")
    k = np.arange(int(np.ceil(10 * np.log10(f_lo_hz / 1000.0) - 1e-9)),
                  int(np.floor(10 * np.log10(f_hi_hz / 1000.0) + 1e-9)) + 1)
    centres = 1000.0 * 10.0 ** (k / 10.0)
    if centres.size == 0:
        raise ValueError(f"no 1/3-octave centre lies in [{f_lo_hz}, {f_hi_hz}] Hz")
    return centres, np.concatenate([centres * 10 ** (-1 / 20), centres[-1:] * 10 ** (1 / 20)])


# ---------------------------------------------------------------------------------------------- Eq. 29
class Eq29Operator:
    """Eq. 29 with the full cross-spectrum as a linear functional on a fixed PSD grid.

    ``rms_phase_error`` interpolates Phi linearly onto a fine grid g (which contains the PSD's bins) and
    integrates (2/A)^2 W(g) T(g) Phi(g) T(g)^H by the trapezoid rule. Both steps are linear in Phi, so
    sigma^2 = Re sum_k sum_ij K_ij[k] Phi_ij[k] with K_ij[k] = sum_g tw_g (2/A)^2 W(g) h_k(g) T_i(g)
    conj(T_j(g)) (tw the trapezoid weights, h_k the interpolation hat of bin k). Same numbers as
    ``rms_phase_error`` on the same grid, to rounding.

    Parameters
    ----------
    model, params, lowpass, f3_hz, flow_kg_s
        As :func:`estimator.rms_error.rms_phase_error`.
    f_hz : (nf,) array
        The PSD grid [Hz] (strictly increasing); every spectrum passed to :meth:`variance` lives on it.
    """

    def __init__(self, model: ModalModel, f_hz, params: PhaseErrorParams, lowpass: LowPassParams | None,
                 *, f3_hz: float | None = None, flow_kg_s: float = 0.0) -> None:
        f = np.asarray(f_hz, dtype=float)
        if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0) or f[0] < 0:
            raise ValueError("f_hz must be a strictly increasing, non-negative 1-D grid of >= 2 points [Hz]")
        self.f_hz = f
        self.f3_hz = drive_frequency_hz(model) if f3_hz is None else float(f3_hz)
        transfer = CasingTransfer(model, flow_kg_s, "act_cor")
        cutoff = None if lowpass is None else float(lowpass.cutoff_hz)
        g = integration_grid(f[0], f[-1], transfer, params.grid, self.f3_hz, cutoff, f)
        t = transfer(g)[1]  # (6, m)
        gain = (2.0 / params.drive_amplitude_m) ** 2 * demodulation_weight(
            g, self.f3_hz, lowpass, params.sample_rate_hz, params.sidebands)
        tw = np.zeros(g.size)
        dg = np.diff(g)
        tw[:-1] += 0.5 * dg
        tw[1:] += 0.5 * dg
        k0 = np.clip(np.searchsorted(f, g, side="right") - 1, 0, f.size - 2)
        frac = np.clip((g - f[k0]) / (f[k0 + 1] - f[k0]), 0.0, 1.0)
        k = np.zeros((f.size, 36), dtype=complex)
        for s in range(0, g.size, GRID_CHUNK):  # T T^H is 36 complex numbers per grid point: bound it
            sl = slice(s, s + GRID_CHUNK)
            tt = np.einsum("im,jm->mij", t[:, sl], np.conj(t[:, sl])).reshape(-1, 36) * (tw * gain)[sl, None]
            np.add.at(k, k0[sl], tt * (1.0 - frac[sl])[:, None])
            np.add.at(k, k0[sl] + 1, tt * frac[sl, None])
        self.kernel = k.reshape(f.size, 6, 6).transpose(1, 2, 0)  # (6, 6, nf)

    def variance(self, phi) -> float:
        """sigma^2 [rad^2] for the cross-spectral matrix phi (6, 6, nf) on :attr:`f_hz` (phi[i, j] =
        E[A_i conj(A_j)], Hermitian), or for independent directions phi (6, nf)."""
        p = np.asarray(phi)
        nf = self.f_hz.size
        if p.shape == (6, nf):
            return float(np.einsum("iik,ik->", self.kernel, p).real)
        if p.shape != (6, 6, nf):
            raise ValueError(f"phi must have shape (6, {nf}) or (6, 6, {nf}), got {p.shape}")
        # sum_ij T_i Phi_ij conj(T_j): the kernel's (i, j) entry pairs with Phi_ij
        return float(np.einsum("ijk,ijk->", self.kernel, p).real)

    def sigma(self, phi) -> float:
        """RMS phase error sqrt(sigma^2) [rad]."""
        return float(np.sqrt(max(self.variance(phi), 0.0)))


# ---------------------------------------------------------------------------------------------- budget
@dataclass(frozen=True)
class ErrorBudget:
    """Eq. 29 variance split by direction and 1/3-octave band.

    Attributes
    ----------
    centres_hz : (nb,) array
    edges_hz : (nb + 1,) array
    direction_rad2 : (6, nb) array
        Auto-spectrum terms (2/A)^2 W |T_i|^2 Phi_ii integrated over each band [rad^2].
    cross_rad2 : (nb,) array
        All cross terms i != j per band [rad^2] (may be negative).
    outside_rad2 : float
        Variance outside the bands (below the first or above the last edge) [rad^2].
    total_rad2 : float
        The whole Eq. 29 variance [rad^2].
    """

    centres_hz: np.ndarray
    edges_hz: np.ndarray
    direction_rad2: np.ndarray
    cross_rad2: np.ndarray
    outside_rad2: float
    total_rad2: float

    @property
    def band_rad2(self) -> np.ndarray:
        """Variance per band, all directions and cross terms [rad^2]."""
        return self.direction_rad2.sum(axis=0) + self.cross_rad2

    @property
    def cumulative_rad2(self) -> np.ndarray:
        """Cumulative variance up to each band's upper edge [rad^2] (the cumulative plot)."""
        return np.cumsum(self.band_rad2)


def error_budget(result: PhaseErrorResult, edges_hz) -> ErrorBudget:
    """Split an Eq. 29 result (:func:`estimator.rms_error.rms_phase_error`) into bands ``edges_hz``."""
    e = np.asarray(edges_hz, dtype=float)
    if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0):
        raise ValueError("edges_hz must be an increasing 1-D array of at least two frequencies")
    g = result.f_hz
    cum_dir = cumulative_trapezoid(result.density_rad2_per_hz, g, axis=1, initial=0.0)
    cum_cross = cumulative_trapezoid(result.cross_density_rad2_per_hz, g, initial=0.0)
    at = np.vstack([np.interp(e, g, c) for c in cum_dir])
    direction = np.diff(at, axis=1)
    cross = np.diff(np.interp(e, g, cum_cross))
    inside = float(direction.sum() + cross.sum())
    centres = np.sqrt(e[:-1] * e[1:])
    return ErrorBudget(centres_hz=centres, edges_hz=e, direction_rad2=direction, cross_rad2=cross,
                       outside_rad2=result.variance_rad2 - inside, total_rad2=result.variance_rad2)


# ---------------------------------------------------------------------------------------------- VC class
@dataclass(frozen=True)
class BandClass:
    """The strictest vibration criterion met in each 1/3-octave band.

    Attributes
    ----------
    centres_hz : (nb,) array
    velocity_rms_m_s : (nb,) array
        The site's 1/3-octave RMS velocity, the largest of the translational directions [m/s].
    worst_direction : tuple of str
        Which translation gave it, per band.
    met : tuple of (str or None)
        The strictest curve defined at that band and not exceeded; None if none is met or no curve is
        defined there (see ``defined``).
    defined : (nb,) bool array
        Whether any curve is defined at the band's centre (the curves span 1-80 Hz).
    overall : str or None
        The strictest curve not exceeded in any band where it is defined (None: not even the loosest).
    """

    centres_hz: np.ndarray
    velocity_rms_m_s: np.ndarray
    worst_direction: tuple[str, ...]
    met: tuple[str | None, ...]
    defined: np.ndarray

    overall: str | None = None


def vc_class_per_band(f_hz, psd_translations, centres_hz, axes=("a_x", "a_y", "a_z")) -> BandClass:
    """VC class per band of the translational auto-spectra ``psd_translations`` (3, nf) [(m/s^2)^2/Hz].

    The velocity of each band is :func:`estimator.vibration_criteria.band_velocity_rms`; the site meets a
    curve in a band when the worst translation does not exceed the curve's 1/3-octave velocity there.
    """
    p = np.asarray(psd_translations, dtype=float)
    c = np.asarray(centres_hz, dtype=float)
    v = np.vstack([band_velocity_rms(f_hz, row, c) for row in p])
    worst_i = np.argmax(v, axis=0)
    worst = v[worst_i, np.arange(c.size)]
    met: list[str | None] = []
    defined = np.zeros(c.size, dtype=bool)
    overall = None
    for name, curve in VC_CURVES.items():  # loosest first
        inside = (c >= curve.f_min_hz) & (c <= curve.f_max_hz)
        if inside.any() and np.all(worst[inside] <= vc_velocity_rms(name, c[inside])):
            overall = name
    for b, fc in enumerate(c):
        best = None
        for name, curve in VC_CURVES.items():  # loosest first: the last one met is the strictest
            if not (curve.f_min_hz <= fc <= curve.f_max_hz):
                continue
            defined[b] = True
            if worst[b] <= float(vc_velocity_rms(name, fc)):
                best = name
        met.append(best)
    return BandClass(centres_hz=c, velocity_rms_m_s=worst, worst_direction=tuple(axes[i] for i in worst_i),
                     met=tuple(met), defined=defined, overall=overall)


# ---------------------------------------------------------------------------------------------- over time
@dataclass(frozen=True)
class WindowedSummary:
    """Per-window RMS errors of a long record.

    Attributes
    ----------
    start_s : (nw,) array
        Start of each window from the record's start [s].
    sigma_rad : (nw,) array
        Eq. 29 RMS phase error of each window [rad].
    percentile, percentile_rad : float
        The percentile asked for [%] and its value [rad] (linear interpolation between windows).
    worst_index : int
        Index of the worst window.
    """

    start_s: np.ndarray
    sigma_rad: np.ndarray
    percentile: float
    percentile_rad: float
    worst_index: int


def windowed_summary(start_s, sigma_rad, percentile: float) -> WindowedSummary:
    """Percentile and worst window of a series of per-window RMS errors."""
    t = np.asarray(start_s, dtype=float)
    s = np.asarray(sigma_rad, dtype=float)
    if t.ndim != 1 or s.shape != t.shape or s.size == 0:
        raise ValueError("start_s and sigma_rad must be 1-D arrays of the same non-zero length")
    return WindowedSummary(start_s=t, sigma_rad=s, percentile=float(percentile),
                           percentile_rad=float(np.percentile(s, percentile)), worst_index=int(np.argmax(s)))
