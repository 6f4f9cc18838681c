"""RMS phase error and mass-flow error caused by casing vibrations (Eq. 29 and 33).

For a disturbance with one-sided acceleration PSD Phi(nu) (six directions, independent or with a full
cross-spectral matrix) the demodulated phase difference has the variance::

    sigma^2 = (2/A)^2 integral_0^inf W(nu) T_ycor(nu) Phi(nu) T_ycor(nu)^H dnu,     A = |y_act|

with W(nu) from :func:`estimator.transmissibility.demodulation_weight`: ``sidebands="both"`` (default)
counts both demodulation products, |L(nu - f3)|^2 + |L(nu + f3)|^2, which is what the linearised
demodulator does; ``"paper"`` keeps Eq. 28's F(nu) = L(nu - f3) only. The two differ by ~7 % for a
1st-order 5 Hz low-pass, ~1 % for 2nd order, nothing visible at 4th order.

Numerics (the point of this module). The tube's modes are lightly damped: the half-power half-width
zeta f is 0.08 Hz at 40 Hz for zeta = 0.002, far narrower than the 1 Hz bins of a 24 000-point Welch
estimate. Integrating on the PSD's own grid under-counts the Coriolis-mode peak (a trial gave 0.58 of
the measured error). Here |T|^2 is evaluated on a non-uniform grid: a uniform base step everywhere, plus
``points_per_half_bandwidth`` points per half-width within +-``half_bandwidths`` half-widths of every
resonance of the model at that flow (and a refinement of the low-pass transition around f3); the PSD is
interpolated onto it linearly (zero outside its frequency range) and the product integrated by the
trapezoidal rule. ``on_psd_grid=True`` gives the naive integral on the PSD's grid for comparison.

Two forms, pick by the excitation:

* :func:`rms_phase_error` for a continuous (random, broadband, floor) spectrum given as a PSD.
* :func:`rms_from_lines` for a line spectrum (multi-sine): sigma^2 = (2/A)^2 sum_k W(f_k) T(f_k) P_k
  T(f_k)^H with P_k the mean-square (cross-)power of line k, e.g. measured over whole periods
  (:mod:`estimator.line_spectrum`). With lines far apart compared with a resonance (1 Hz lines, a
  resonance ~0.16 Hz wide) a resonance between two lines contributes (almost) nothing while the PSD
  integral, which smears each line over a bin, would count the whole peak; with several lines per
  half-power bandwidth (Table 2's grid) the two forms agree. :func:`line_powers_from_psd` recovers
  P_k from a Welch PSD of a multi-sine.

The mass-flow error is sigma / |S| with the sensitivity S = d delta_phi / d mdot (Eq. 20): pass it from
:func:`meter.coriolis_modes.sensitivity_harmonic` or let it be computed here with that function (exact
derivative of the driven steady-state phase difference at f3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid

from estimator.transmissibility import SIDEBANDS, CasingTransfer, demodulation_weight, drive_frequency_hz
from meter.coriolis_modes import sensitivity_harmonic
from meter.lowpass import LowPassParams
from meter.modal import ModalModel
from paramdoc import documented, param, table

#: Relative tolerance on the Hermitian symmetry of a cross-spectral matrix input.
HERMITIAN_RTOL = 1e-9


@documented
@dataclass(frozen=True)
class FineGridParams:
    """Integration grid of Eq. 29."""

    base_step_hz: float = param(0.05, "Hz", "Uniform base step of the grid over the PSD's whole range.")
    half_bandwidths: float = param(
        50.0, "-",
        "Half-width of the refined region around each resonance, in half-power half-widths zeta_i f_i.",
    )
    points_per_half_bandwidth: float = param(
        10.0, "-",
        "Grid points per half-power half-width in the refined regions (also per low-pass cut-off around "
        "f3); 10 gives 8 mHz at 40 Hz, zeta = 0.002.",
    )
    def __post_init__(self) -> None:
        for name in ("base_step_hz", "half_bandwidths", "points_per_half_bandwidth"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")


@documented
@dataclass(frozen=True)
class PhaseErrorParams:
    """The RMS phase error of Eq. 29/33 (``[analysis.phase_error]``)."""

    drive_amplitude_m: float = param(
        5.0e-6, "m",
        "Actuation amplitude |y_act| = A of Eq. 27, held constant by the drive loop. Not published; kept "
        "equal to the instrument's set-point [meter.drive] amplitude_m so that Eq. 29 and the simulated "
        "meter agree (sigma_dphi scales as 1/A, the flow error likewise).",
    )
    sample_rate_hz: float = param(
        24000.0, "Hz",
        "Sample rate of the digital demodulator (Section 4.1: 24 kHz). The low-pass response of Eq. 28/29 "
        "is the digital filter's, evaluated at this rate.",
    )
    sidebands: str = param(
        "both", "",
        'Demodulation products counted in Eq. 29: "both" = |L(nu - f3)|^2 + |L(nu + f3)|^2 (the linearised '
        "demodulator), \"paper\" = |L(nu - f3)|^2 only (Eq. 28's F(nu) = L(nu - f3)).",
    )
    grid: FineGridParams = table(FineGridParams)
    def __post_init__(self) -> None:
        if not (np.isfinite(self.drive_amplitude_m) and self.drive_amplitude_m > 0):
            raise ValueError(f"drive_amplitude_m must be positive [m], got {self.drive_amplitude_m}")
        if not (np.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be positive [Hz], got {self.sample_rate_hz}")
        if self.sidebands not in SIDEBANDS:
            raise ValueError(f"sidebands must be one of {SIDEBANDS}, got {self.sidebands!r}")
        if not isinstance(self.grid, FineGridParams):
            raise ValueError(f"grid must be FineGridParams, got {type(self.grid).__name__}")


@dataclass(frozen=True)
class PhaseErrorResult:
    """Eq. 29 evaluated for one disturbance spectrum.

    Attributes
    ----------
    sigma_rad : float
        RMS phase error sigma_dphi [rad].
    variance_rad2 : float
        sigma^2 [rad^2].
    per_direction_rad2 : (6,) array
        Variance from each direction's auto-spectrum [rad^2].
    cross_rad2 : float
        Variance from cross-spectra between directions [rad^2] (0 for independent directions).
    f_hz : (m,) array
        Integration grid [Hz].
    density_rad2_per_hz : (6, m) array
        Per-direction integrand (2/A)^2 W |T_i|^2 Phi_ii [rad^2/Hz].
    cross_density_rad2_per_hz : (m,) array
        Integrand of the cross terms [rad^2/Hz].
    cumulative_rad2 : (m,) array
        Cumulative variance from the lowest frequency up to each grid point [rad^2].
    f3_hz, drive_amplitude_m, flow_kg_s : float
    sidebands : str
    sensitivity_rad_s_per_kg : float
        S of Eq. 20 used for the flow error (NaN if the model's drive reaches no sensor).
    flow_error_kg_s : float
        RMS mass-flow error sigma / |S| [kg/s] (NaN without a sensitivity).
    """

    sigma_rad: float
    variance_rad2: float
    per_direction_rad2: np.ndarray
    cross_rad2: float
    f_hz: np.ndarray
    density_rad2_per_hz: np.ndarray
    cross_density_rad2_per_hz: np.ndarray
    cumulative_rad2: np.ndarray
    f3_hz: float
    drive_amplitude_m: float
    flow_kg_s: float
    sidebands: str
    sensitivity_rad_s_per_kg: float
    flow_error_kg_s: float

    def band_variance(self, edges_hz) -> np.ndarray:
        """Variance [rad^2] in each band [edges[k], edges[k+1]] (interpolated on the cumulative curve)."""
        e = np.asarray(edges_hz, dtype=float)
        if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0):
            raise ValueError("edges_hz must be an increasing 1-D array of at least two frequencies")
        return np.diff(np.interp(e, self.f_hz, self.cumulative_rad2))


@dataclass(frozen=True)
class LinePhaseErrorResult:
    """Eq. 29 as a sum over the lines of a multi-sine.

    Attributes
    ----------
    sigma_rad, variance_rad2 : float
    per_direction_rad2 : (6,) array
    line_f_hz : (nl,) array
    line_variance_rad2 : (6, nl) array
        (2/A)^2 W(f_k) |T_i(f_k)|^2 P_ik [rad^2] (the auto terms; ``per_direction_rad2`` their sums).
    cumulative_rad2 : (nl,) array
        Cumulative variance over lines in order of frequency (cross terms included).
    f3_hz, drive_amplitude_m, flow_kg_s, sidebands, sensitivity_rad_s_per_kg, flow_error_kg_s
        As in :class:`PhaseErrorResult`.
    """

    sigma_rad: float
    variance_rad2: float
    per_direction_rad2: np.ndarray
    line_f_hz: np.ndarray
    line_variance_rad2: np.ndarray
    cumulative_rad2: np.ndarray
    f3_hz: float
    drive_amplitude_m: float
    flow_kg_s: float
    sidebands: str
    sensitivity_rad_s_per_kg: float
    flow_error_kg_s: float


# ---------------------------------------------------------------------------------------------- inputs
def _check_grid(f_hz, name: str = "f_hz", min_size: int = 2) -> np.ndarray:
    f = np.asarray(f_hz, dtype=float)
    if f.ndim != 1 or f.size < min_size:
        raise ValueError(f"{name} must be a 1-D array of at least {min_size} frequencies [Hz], got shape {f.shape}")
    if not np.all(np.isfinite(f)) or f[0] < 0:
        raise ValueError(f"{name} must be finite (no NaN or inf) and non-negative [Hz]")
    bad = np.flatnonzero(np.diff(f) <= 0)
    if bad.size:
        raise ValueError(f"{name} must be strictly increasing; index {bad[0] + 1} ({f[bad[0] + 1]} Hz) is not")
    return f


def _check_psd(phi, nf: int) -> np.ndarray:
    p = np.asarray(phi)
    if p.shape == (6, nf):
        p = np.asarray(p, dtype=float)
        if not np.all(np.isfinite(p)):
            raise ValueError("phi contains NaN or inf")
        if np.any(p < 0):
            i, k = np.argwhere(p < 0)[0]
            raise ValueError(f"phi must be non-negative; direction {i}, frequency index {k} is {p[i, k]}")
        return p
    if p.shape == (6, 6, nf):
        p = np.asarray(p, dtype=complex)
        if not np.all(np.isfinite(p)):
            raise ValueError("phi contains NaN or inf")
        scale = np.abs(p).max() if p.size else 0.0
        if np.abs(p - np.conj(np.transpose(p, (1, 0, 2)))).max() > HERMITIAN_RTOL * max(scale, 1e-300):
            raise ValueError("the cross-spectral matrix phi (6, 6, nf) must be Hermitian in its first two axes")
        diag = np.real(np.einsum("iif->if", p))
        if np.any(diag < 0):
            raise ValueError("the auto-spectra (diagonal of phi) must be non-negative")
        return p
    raise ValueError(f"phi must have shape (6, {nf}) or (6, 6, {nf}), got {p.shape}")


def _lowpass_cutoff(lowpass: LowPassParams | None) -> float | None:
    return None if lowpass is None else float(lowpass.cutoff_hz)


def integration_grid(
    f_lo_hz: float,
    f_hi_hz: float,
    transfer: CasingTransfer,
    grid: FineGridParams,
    f3_hz: float | None = None,
    cutoff_hz: float | None = None,
    include=None,
) -> np.ndarray:
    """The non-uniform Eq. 29 grid on [f_lo, f_hi] [Hz] (see module docstring).

    ``include`` adds given frequencies (e.g. the PSD's own grid, so its knots are kept).
    """
    parts = [np.linspace(f_lo_hz, f_hi_hz, int(np.ceil((f_hi_hz - f_lo_hz) / grid.base_step_hz)) + 1)]
    centres, halfwidths = transfer.resonances()
    regions = list(zip(centres, halfwidths, strict=True))
    if f3_hz is not None and cutoff_hz is not None:
        regions.append((f3_hz, cutoff_hz))
    for fc, hw in regions:
        if hw <= 0:
            continue
        lo = max(f_lo_hz, fc - grid.half_bandwidths * hw)
        hi = min(f_hi_hz, fc + grid.half_bandwidths * hw)
        if hi <= lo:
            continue
        step = hw / grid.points_per_half_bandwidth
        if step >= grid.base_step_hz:
            continue
        parts.append(np.linspace(lo, hi, int(np.ceil((hi - lo) / step)) + 1))
    if include is not None:
        inc = np.asarray(include, dtype=float)
        parts.append(inc[(inc >= f_lo_hz) & (inc <= f_hi_hz)])
    return np.unique(np.concatenate(parts))


def _check_undamped(transfer: CasingTransfer, f_lo: float, f_hi: float) -> None:
    centres, halfwidths = transfer.resonances()
    bad = (halfwidths <= 0) & (centres >= f_lo) & (centres <= f_hi)
    if np.any(bad):
        raise ValueError(
            f"undamped resonance(s) at {centres[bad].round(3).tolist()} Hz inside the PSD range: Eq. 29 "
            "diverges; give the model nonzero damping_ratios"
        )


def _sensitivity(model: ModalModel, f3_hz: float, flow_kg_s: float) -> float:
    """S = d delta_phi / d mdot [rad s/kg] of the driven steady state at f3 (Eq. 20), or NaN if the
    drive reaches no sensor (then there is no phase and no sensitivity)."""
    try:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = sensitivity_harmonic(model, flow_kg_s, f3_hz)
    except np.linalg.LinAlgError as exc:
        raise ValueError("the driven steady state at f3 is singular (undamped drive mode)") from exc
    return s if np.isfinite(s) else float("nan")


def _flow_error(sigma: float, s: float) -> float:
    if np.isnan(s):
        return float("nan")
    return float("inf") if s == 0 else sigma / abs(s)


# ---------------------------------------------------------------------------------------------- Eq. 29
def rms_phase_error(
    model: ModalModel,
    f_hz,
    phi,
    params: PhaseErrorParams,
    lowpass: LowPassParams | None,
    *,
    f3_hz: float | None = None,
    flow_kg_s: float = 0.0,
    sensitivity_rad_s_per_kg: float | None = None,
    on_psd_grid: bool = False,
) -> PhaseErrorResult:
    """Eq. 29/33: RMS phase error [rad] for a casing-acceleration PSD.

    Parameters
    ----------
    model : ModalModel
    f_hz : (nf,) array
        PSD frequencies [Hz], strictly increasing, >= 0. The integral runs over [f_hz[0], f_hz[-1]].
    phi : (6, nf) or (6, 6, nf) array
        One-sided PSD [(m/s^2)^2/Hz, (rad/s^2)^2/Hz] of a0 in :data:`meter.modal.CASING_AXES` order,
        independent directions; or the full cross-spectral matrix phi[i, j] = S_{a_i a_j} with the
        convention E[A_i conj(A_j)] (= ``scipy.signal.csd(a_j, a_i)``), Hermitian.
    params : PhaseErrorParams
        |y_act|, sample rate, sidebands and the integration grid.
    lowpass : LowPassParams or None
        Demodulator low-pass (``None``: no filter, L = 1).
    f3_hz : float, optional
        Drive frequency [Hz]; default the drive mode's natural frequency.
    flow_kg_s : float
        Mass flow [kg/s] (C_red couples the modes).
    sensitivity_rad_s_per_kg : float, optional
        S for the flow error; default computed from the model at f3 and ``flow_kg_s``.
    on_psd_grid : bool
        Integrate on the PSD's own grid instead of the fine grid (the naive evaluation; for comparison).
    """
    f_psd = _check_grid(f_hz)
    p = _check_psd(phi, f_psd.size)
    f3 = drive_frequency_hz(model) if f3_hz is None else float(f3_hz)
    transfer = CasingTransfer(model, flow_kg_s, "act_cor")
    _check_undamped(transfer, f_psd[0], f_psd[-1])
    if on_psd_grid:
        g = f_psd
    else:
        g = integration_grid(f_psd[0], f_psd[-1], transfer, params.grid, f3, _lowpass_cutoff(lowpass), f_psd)
    t = transfer(g)[1]  # (6, m): y_cor per a0
    gain = (2.0 / params.drive_amplitude_m) ** 2 * demodulation_weight(
        g, f3, lowpass, params.sample_rate_hz, params.sidebands
    )
    if p.ndim == 2:
        p_g = np.vstack([np.interp(g, f_psd, p[i], left=0.0, right=0.0) for i in range(6)])
        dens = gain[None, :] * np.abs(t) ** 2 * p_g
        cross = np.zeros(g.size)
    else:
        p_g = np.empty((6, 6, g.size), dtype=complex)
        for i in range(6):
            for j in range(6):
                p_g[i, j] = np.interp(g, f_psd, p[i, j].real, left=0.0, right=0.0) + 1j * np.interp(
                    g, f_psd, p[i, j].imag, left=0.0, right=0.0
                )
        full = np.einsum("if,ijf,jf->ijf", t, p_g, np.conj(t)).real
        dens = gain[None, :] * np.einsum("iif->if", full)
        cross = gain * (full.sum(axis=(0, 1)) - np.einsum("iif->f", full))
    per_dir = np.trapezoid(dens, g, axis=1)
    cross_var = float(np.trapezoid(cross, g))
    cumulative = cumulative_trapezoid(dens.sum(axis=0) + cross, g, initial=0.0)
    var = float(per_dir.sum() + cross_var)
    sigma = float(np.sqrt(max(var, 0.0)))
    s = _sensitivity(model, f3, float(flow_kg_s)) if sensitivity_rad_s_per_kg is None else float(
        sensitivity_rad_s_per_kg
    )
    return PhaseErrorResult(
        sigma_rad=sigma,
        variance_rad2=var,
        per_direction_rad2=per_dir,
        cross_rad2=cross_var,
        f_hz=g,
        density_rad2_per_hz=dens,
        cross_density_rad2_per_hz=cross,
        cumulative_rad2=cumulative,
        f3_hz=f3,
        drive_amplitude_m=params.drive_amplitude_m,
        flow_kg_s=float(flow_kg_s),
        sidebands=params.sidebands,
        sensitivity_rad_s_per_kg=s,
        flow_error_kg_s=_flow_error(sigma, s),
    )


def rms_from_lines(
    model: ModalModel,
    line_f_hz,
    line_power,
    params: PhaseErrorParams,
    lowpass: LowPassParams | None,
    *,
    f3_hz: float | None = None,
    flow_kg_s: float = 0.0,
    sensitivity_rad_s_per_kg: float | None = None,
) -> LinePhaseErrorResult:
    """Eq. 29 for a line spectrum: sigma^2 = (2/A)^2 sum_k W(f_k) sum_ij T_i(f_k) P_k[i, j] conj(T_j(f_k)).

    Parameters
    ----------
    line_f_hz : (nl,) array
        Line frequencies [Hz], strictly increasing.
    line_power : (6, nl) array or (6, 6, nl) complex array
        Mean-square acceleration of each line and direction [(m/s^2)^2 or (rad/s^2)^2] (amplitude^2 / 2
        for a sine), directions independent; or the full cross-power matrix per line,
        P_k[i, j] = C_ik conj(C_jk) / 2 (Hermitian; :meth:`estimator.line_spectrum.LineSpectrum.cross_power`),
        which gives sigma^2 = (2/A)^2 sum_k W(f_k) T(f_k) P_k T(f_k)^H, the line form of Eq. 29 with
        the cross-spectra.
    Other parameters as :func:`rms_phase_error` (``params.grid`` is not used).

    Notes
    -----
    A line exactly at f3 maps to DC in the phase (a bias depending on its phase, not a noise); the
    formula then gives its mean square over the line's phase.
    """
    f = _check_grid(line_f_hz, "line_f_hz", min_size=1)
    p = np.asarray(line_power)
    if p.shape not in ((6, f.size), (6, 6, f.size)):
        raise ValueError(f"line_power must have shape (6, {f.size}) or (6, 6, {f.size}), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("line_power must be finite")
    if p.ndim == 2:
        if np.iscomplexobj(p) or np.any(p < 0):
            raise ValueError("line_power (6, nl) must be real and non-negative")
    else:
        diag = np.einsum("iik->ik", p)
        scale = np.max(np.abs(diag)) if diag.size else 0.0
        if np.any(diag.real < 0) or np.max(np.abs(p - np.conj(np.transpose(p, (1, 0, 2)))), initial=0.0) > (
                HERMITIAN_RTOL * scale):
            raise ValueError("line_power (6, 6, nl) must be Hermitian with a non-negative diagonal per line")
    f3 = drive_frequency_hz(model) if f3_hz is None else float(f3_hz)
    t = CasingTransfer(model, flow_kg_s, "act_cor")(f)[1]
    gain = (2.0 / params.drive_amplitude_m) ** 2 * demodulation_weight(
        f, f3, lowpass, params.sample_rate_hz, params.sidebands
    )
    if p.ndim == 2:
        lines = gain[None, :] * np.abs(t) ** 2 * p
        total = lines.sum(axis=0)
    else:
        lines = gain[None, :] * np.abs(t) ** 2 * np.einsum("iik->ik", p).real
        total = gain * np.einsum("ik,ijk,jk->k", t, p, np.conj(t)).real
    var = float(total.sum())
    sigma = float(np.sqrt(max(var, 0.0)))
    s = _sensitivity(model, f3, float(flow_kg_s)) if sensitivity_rad_s_per_kg is None else float(
        sensitivity_rad_s_per_kg
    )
    return LinePhaseErrorResult(
        sigma_rad=sigma,
        variance_rad2=var,
        per_direction_rad2=lines.sum(axis=1),
        line_f_hz=f,
        line_variance_rad2=lines,
        cumulative_rad2=np.cumsum(total),
        f3_hz=f3,
        drive_amplitude_m=params.drive_amplitude_m,
        flow_kg_s=float(flow_kg_s),
        sidebands=params.sidebands,
        sensitivity_rad_s_per_kg=s,
        flow_error_kg_s=_flow_error(sigma, s),
    )


def line_powers_from_psd(f_hz, phi, line_f_hz) -> np.ndarray:
    """Mean-square power P_ik of each line of a multi-sine from its (Welch) PSD, shape (6, nl).

    The PSD (linearly interpolated) is integrated over each line's cell, bounded by the midpoints to the
    neighbouring lines (half the spacing beyond the first and last line), so that a line's power is
    recovered whatever window leakage spread it over a few bins.
    """
    f = _check_grid(f_hz)
    p = _check_psd(phi, f.size)
    if p.ndim != 2:
        raise ValueError("line_powers_from_psd takes auto-spectra phi (6, nf)")
    lf = _check_grid(line_f_hz, "line_f_hz")
    mid = 0.5 * (lf[1:] + lf[:-1])
    edges = np.concatenate([[lf[0] - (mid[0] - lf[0])], mid, [lf[-1] + (lf[-1] - mid[-1])]])
    g = np.unique(np.concatenate([f, edges]))
    out = np.empty((6, lf.size))
    for i in range(6):
        cum = cumulative_trapezoid(np.interp(g, f, p[i], left=0.0, right=0.0), g, initial=0.0)
        out[i] = np.diff(np.interp(edges, g, cum))
    return out
