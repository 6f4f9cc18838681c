"""The demodulator's low-pass filter (Eq. 21-24), shared by the instrument and the Eq. 28-29 model.

One parameter set describes the filter; :func:`design_sos` gives the digital filter the instrument runs
(second-order sections, bilinear transform with pre-warping at the cut-off, so the digital response
matches the analog prototype near the pass band), and :func:`response` gives the complex response L(f)
that Eq. 28's band-pass F(nu) = L(nu - f3) is built from. Using the digital response in Eq. 29 keeps
model and instrument consistent by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from paramdoc import documented, param

FILTER_KINDS = ("butter", "bessel", "cheby1")


@documented
@dataclass(frozen=True)
class LowPassParams:
    """Low-pass filter of the phase demodulator (Eq. 21-24), also F(nu) of Eq. 28 and Eq. 29.

    Reading of the paper's "10 Hz band-pass around omega_3" (Fig. 6): the band-pass is 10 Hz wide in total,
    so with Eq. 28 ("bandwidth two times the cut-off") the low-pass cut-off is 5 Hz. The order is not
    published. Order 3: with order 2 the first Coriolis resonance (0.17 Hz wide at zeta = 0.002) carries
    ~70 % of Eq. 29's variance, and a 60 s record then measures the RMS error only to ~9 % (one standard
    deviation: too few independent samples of so narrow a band), against the paper's 1-10 % agreement;
    with order 3 the band around f3 dominates (~94 %) and the same record gives ~2 %.
    """

    kind: str = param("butter", "", 'Filter family: "butter", "bessel" or "cheby1".')
    order: int = param(3, "-", "Filter order (1-8).")
    cutoff_hz: float = param(
        5.0, "Hz",
        "Cut-off frequency f_c (-3 dB for Butterworth/Bessel, ripple edge for Chebyshev). The equivalent "
        "band-pass F(nu) of Eq. 28 around f3 has a bandwidth of 2 f_c.",
    )
    ripple_db: float = param(0.5, "dB", "Pass-band ripple, used by cheby1 only.")
    def __post_init__(self) -> None:
        if self.kind not in FILTER_KINDS:
            raise ValueError(f"low-pass kind must be one of {FILTER_KINDS}, got {self.kind!r}")
        if not (isinstance(self.order, int) and 1 <= self.order <= 8):
            raise ValueError(f"low-pass order must be an integer in 1..8, got {self.order!r}")
        if not (np.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"low-pass cutoff_hz must be positive, got {self.cutoff_hz}")
        if not (np.isfinite(self.ripple_db) and self.ripple_db > 0):
            raise ValueError(f"low-pass ripple_db must be positive, got {self.ripple_db}")


def design_sos(params: LowPassParams, fs_hz: float) -> np.ndarray:
    """Digital second-order sections of the low-pass filter at sample rate ``fs_hz`` [Hz]."""
    if params.cutoff_hz >= fs_hz / 2:
        raise ValueError(f"low-pass cutoff {params.cutoff_hz} Hz is not below Nyquist ({fs_hz / 2} Hz)")
    if params.kind == "butter":
        return signal.butter(params.order, params.cutoff_hz, fs=fs_hz, output="sos")
    if params.kind == "bessel":
        return signal.bessel(params.order, params.cutoff_hz, fs=fs_hz, output="sos", norm="mag")
    return signal.cheby1(params.order, params.ripple_db, params.cutoff_hz, fs=fs_hz, output="sos")


def response(params: LowPassParams, f_hz: np.ndarray, fs_hz: float) -> np.ndarray:
    """Complex frequency response L(f) of the digital filter at frequencies ``f_hz`` [Hz].

    Negative frequencies are allowed (L(-f) = conj(L(f))), so Eq. 28's F(nu) = L(nu - f3) can be
    evaluated directly.
    """
    f = np.asarray(f_hz, dtype=float)
    _, h = signal.sosfreqz(design_sos(params, fs_hz), worN=np.abs(f).ravel(), fs=fs_hz)
    h = h.reshape(f.shape)
    return np.where(f < 0, np.conj(h), h)
