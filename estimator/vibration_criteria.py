"""Generic vibration criteria (VC curves, ISO building curves) as acceleration PSDs for Eq. 29.

The paper compares its disturbance spectra with the Vibration Criterion curves (Fig. 10, ref. [18]). The
curves are limits on the RMS velocity in one-third-octave bands:

==========================  ================  ==================================================
curve                       v_rms [um/s]      shape
==========================  ================  ==================================================
ISO workshop                800               constant acceleration 4-8 Hz, constant velocity 8-80 Hz
ISO office                  400               as above
ISO residential (day)       200               as above
ISO operating theatre       100               as above
VC-A                        50                constant acceleration 4-8 Hz, constant velocity 8-80 Hz
VC-B                        25                as VC-A
VC-C                        12.5              constant velocity 4-80 Hz
VC-D                        6.25              constant velocity 4-80 Hz
VC-E                        3.12              constant velocity 4-80 Hz
VC-F                        1.6               constant velocity 1-80 Hz
VC-G                        0.78              constant velocity 1-80 Hz
==========================  ================  ==================================================

Sources: C. G. Gordon, "Generic criteria for vibration-sensitive equipment", Proc. SPIE 1619 (1991)
(VC-A to VC-E and the ISO curves, which follow ISO 2631-2:1989 / ISO 10811 building guidelines), and
H. Amick, M. Gendreau, T. Busch, C. Gordon, "Evolving criteria for research facilities: vibration",
Proc. SPIE 5933 (2005) (VC-F, VC-G; the revision also lists the curves from 1 Hz). Levels are the
published (rounded) metric values. Reading chosen here: the constant-acceleration segment below 8 Hz of
VC-A, VC-B and the ISO curves as in Gordon (1991); the lower end 4 Hz for the 1991 curves and 1 Hz for
VC-F/G. The values were not checked against the original papers from this repository (not available);
treat the shapes below 8 Hz as approximate.

Conversion to a one-sided acceleration PSD: a band of centre fc carries a_rms = 2 pi fc v_rms (a
narrow-band approximation at fc), spread evenly over the one-third-octave bandwidth
B = fc (2^(1/6) - 2^(-1/6)) ~ 0.2316 fc, so PSD(fc) = (2 pi fc v_rms)^2 / B [(m/s^2)^2/Hz]. Evaluated at
every frequency f as if f were a band centre, this gives a smooth PSD whose band integrals reproduce
the curve to within 1 % (the PSD varies across a band).

The Eq. 29 model needs the PSD where the tube is sensitive (the 40 Hz Coriolis mode and the 87 Hz drive
mode, above the curves' 80 Hz end): :class:`VcSpectrumParams` ``extend`` continues each curve beyond its
range (constant velocity above, its low-frequency law below).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paramdoc import documented, param

#: One-third-octave bandwidth per centre frequency, B / fc = 2^(1/6) - 2^(-1/6) (base-2 bands).
THIRD_OCTAVE_BANDWIDTH_PER_HZ = 2.0 ** (1.0 / 6.0) - 2.0 ** (-1.0 / 6.0)

_SOURCE_1991 = "Gordon 1991 (Proc. SPIE 1619)"
_SOURCE_2005 = "Amick et al. 2005 (Proc. SPIE 5933)"
_SOURCE_ISO = "ISO 2631-2:1989 / ISO 10811 building guidelines, as drawn by Gordon 1991"


@dataclass(frozen=True)
class VcCurve:
    """One criterion curve.

    Attributes
    ----------
    name : str
    velocity_rms_m_s : float
        One-third-octave RMS velocity of the flat part [m/s].
    corner_hz : float
        Below this frequency the curve is constant acceleration, v = v0 corner/f (0: flat throughout).
    f_min_hz, f_max_hz : float
        Range over which the curve is defined [Hz].
    source : str
    """

    name: str
    velocity_rms_m_s: float
    corner_hz: float
    f_min_hz: float
    f_max_hz: float
    source: str


_UM = 1e-6
VC_CURVES: dict[str, VcCurve] = {
    c.name: c
    for c in (
        VcCurve("ISO-workshop", 800 * _UM, 8.0, 4.0, 80.0, _SOURCE_ISO),
        VcCurve("ISO-office", 400 * _UM, 8.0, 4.0, 80.0, _SOURCE_ISO),
        VcCurve("ISO-residential-day", 200 * _UM, 8.0, 4.0, 80.0, _SOURCE_ISO),
        VcCurve("ISO-operating-theatre", 100 * _UM, 8.0, 4.0, 80.0, _SOURCE_ISO),
        VcCurve("VC-A", 50 * _UM, 8.0, 4.0, 80.0, _SOURCE_1991),
        VcCurve("VC-B", 25 * _UM, 8.0, 4.0, 80.0, _SOURCE_1991),
        VcCurve("VC-C", 12.5 * _UM, 0.0, 4.0, 80.0, _SOURCE_1991),
        VcCurve("VC-D", 6.25 * _UM, 0.0, 4.0, 80.0, _SOURCE_1991),
        VcCurve("VC-E", 3.12 * _UM, 0.0, 4.0, 80.0, _SOURCE_1991),
        VcCurve("VC-F", 1.6 * _UM, 0.0, 1.0, 80.0, _SOURCE_2005),
        VcCurve("VC-G", 0.78 * _UM, 0.0, 1.0, 80.0, _SOURCE_2005),
    )
}


def vc_names() -> tuple[str, ...]:
    """Names of the known curves, loosest first."""
    return tuple(VC_CURVES)


def vc_curve(name: str) -> VcCurve:
    """The curve ``name`` (case-insensitive); ValueError listing the known names otherwise."""
    for key, curve in VC_CURVES.items():
        if isinstance(name, str) and key.lower() == name.lower():
            return curve
    raise ValueError(f"unknown vibration criterion {name!r}; known: {', '.join(VC_CURVES)}")


def _freqs(f_hz) -> np.ndarray:
    f = np.asarray(f_hz, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("f_hz must be finite and positive [Hz]")
    return f


def vc_velocity_rms(name: str, f_hz, extend: bool = False) -> np.ndarray:
    """One-third-octave RMS velocity limit [m/s] of curve ``name`` at band centres ``f_hz`` [Hz].

    Outside the curve's defined range a ValueError is raised unless ``extend``: then the curve continues
    at constant velocity above ``f_max_hz`` and with its low-frequency law below ``f_min_hz``.
    """
    c = vc_curve(name)
    f = _freqs(f_hz)
    if not extend and (np.any(f < c.f_min_hz) or np.any(f > c.f_max_hz)):
        raise ValueError(
            f"{c.name} is defined from {c.f_min_hz} to {c.f_max_hz} Hz; got {f.min()}..{f.max()} Hz "
            "(pass extend=True to continue the curve)"
        )
    v = np.full(f.shape, c.velocity_rms_m_s)
    if c.corner_hz > 0:
        v = np.where(f < c.corner_hz, c.velocity_rms_m_s * c.corner_hz / f, v)
    return v


def third_octave_velocity_to_psd(f_hz, velocity_rms_m_s) -> np.ndarray:
    """One-sided acceleration PSD [(m/s^2)^2/Hz] from 1/3-octave RMS velocity v at centre f.

    PSD = (2 pi f v)^2 / B, B = f (2^(1/6) - 2^(-1/6)).
    """
    f = _freqs(f_hz)
    v = np.asarray(velocity_rms_m_s, dtype=float)
    return (2 * np.pi * f * v) ** 2 / (THIRD_OCTAVE_BANDWIDTH_PER_HZ * f)


def psd_to_third_octave_velocity(f_hz, psd) -> np.ndarray:
    """Inverse of :func:`third_octave_velocity_to_psd`: v = sqrt(PSD B) / (2 pi f) [m/s]."""
    f = _freqs(f_hz)
    p = np.asarray(psd, dtype=float)
    if np.any(p < 0):
        raise ValueError("psd must be non-negative")
    return np.sqrt(p * THIRD_OCTAVE_BANDWIDTH_PER_HZ * f) / (2 * np.pi * f)


def band_velocity_rms(f_hz, psd, centres_hz) -> np.ndarray:
    """RMS velocity [m/s] in one-third-octave bands of an acceleration PSD (for comparison with a curve).

    Integrates the PSD (linear interpolation, trapezoid) over [fc 2^(-1/6), fc 2^(1/6)] and divides the
    acceleration RMS by 2 pi fc (the same narrow-band approximation as the curves' conversion).
    """
    f = _freqs(f_hz)
    p = np.asarray(psd, dtype=float)
    if f.ndim != 1 or p.shape != f.shape or np.any(np.diff(f) <= 0):
        raise ValueError("f_hz must be increasing and psd must have the same shape")
    out = []
    for fc in np.atleast_1d(_freqs(centres_hz)):
        lo, hi = fc * 2 ** (-1 / 6), fc * 2 ** (1 / 6)
        inside = (f > lo) & (f < hi)
        g = np.concatenate([[lo], f[inside], [hi]])
        a2 = np.trapezoid(np.interp(g, f, p, left=0.0, right=0.0), g)
        out.append(np.sqrt(a2) / (2 * np.pi * fc))
    return np.array(out)


def vc_acceleration_psd(name: str, f_hz, extend: bool = False) -> np.ndarray:
    """One-sided acceleration PSD [(m/s^2)^2/Hz] of curve ``name`` at ``f_hz`` [Hz]."""
    f = _freqs(f_hz)
    return third_octave_velocity_to_psd(f, vc_velocity_rms(name, f, extend))


@documented
@dataclass(frozen=True)
class VcSpectrumParams:
    """How a VC curve becomes a six-direction casing-acceleration PSD (``bench model error --vc NAME``)."""

    f_min_hz: float = param(
        1.0, "Hz",
        "Lower end of the PSD's frequency range; the range covers the paper model's modes up to 525 Hz and "
        "the multi-sine range (1-550 Hz).",
    )
    f_max_hz: float = param(1000.0, "Hz", "Upper end of the PSD's frequency range.")
    df_hz: float = param(
        0.5, "Hz", "Grid step of the PSD (the curves are smooth; Eq. 29 refines near the resonances itself)."
    )
    rotation_per_m: float = param(
        0.0, "1/m",
        "Rotational PSD = rotation_per_m^2 x translational PSD, i.e. an angular acceleration equal to the "
        "translation divided by a length 1/rotation_per_m; 0 = no casing rotation. The VC curves are "
        "translational limits only; floors rarely rotate enough to matter for a tube whose rotation "
        "coupling is ~1 % of its translation coupling per metre.",
    )
    extend: bool = param(
        True, "",
        "Continue each curve beyond its defined range (constant velocity above 80 Hz, its low-frequency law "
        "below the lower end; see vc_velocity_rms); needed because the drive mode (87 Hz) lies above 80 Hz.",
    )
    def __post_init__(self) -> None:
        if not (np.isfinite(self.f_min_hz) and self.f_min_hz > 0):
            raise ValueError(f"f_min_hz must be positive, got {self.f_min_hz}")
        if not (np.isfinite(self.f_max_hz) and self.f_max_hz > self.f_min_hz):
            raise ValueError(f"f_max_hz must exceed f_min_hz, got {self.f_max_hz}")
        if not (np.isfinite(self.df_hz) and 0 < self.df_hz <= self.f_max_hz - self.f_min_hz):
            raise ValueError(f"df_hz must be positive and below the range, got {self.df_hz}")
        if not (np.isfinite(self.rotation_per_m) and self.rotation_per_m >= 0):
            raise ValueError(f"rotation_per_m must be >= 0 [1/m], got {self.rotation_per_m}")
        if not isinstance(self.extend, bool):
            raise ValueError(f"extend must be a bool, got {self.extend!r}")


def vc_psd6(name: str, params: VcSpectrumParams) -> tuple[np.ndarray, np.ndarray]:
    """Six-direction one-sided PSD at the level of curve ``name``, independent directions.

    The three translations get the curve's PSD; the rotations rotation_per_m^2 times it.

    Returns
    -------
    f_hz : (nf,) array [Hz]
    phi : (6, nf) array
        [(m/s^2)^2/Hz] for a_x, a_y, a_z; [(rad/s^2)^2/Hz] for alpha_Rx, alpha_Ry, alpha_Rz.
    """
    n = int(np.floor((params.f_max_hz - params.f_min_hz) / params.df_hz + 1e-9)) + 1
    f = params.f_min_hz + params.df_hz * np.arange(n)
    p = vc_acceleration_psd(name, f, params.extend)
    phi = np.vstack([p, p, p] + [params.rotation_per_m**2 * p] * 3)
    return f, phi
