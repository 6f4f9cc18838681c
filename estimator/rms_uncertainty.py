"""Random error of an RMS value measured over a finite record, and the record length a target needs.

A stationary Gaussian signal of one-sided PSD G(f), averaged over a record of T seconds, gives a
mean-square estimate whose normalised random error (standard deviation / true value) is (Bendat and
Piersol, Random Data, 4th ed., Eq. 8.108 with the statistical bandwidth of their Eq. 8.162)

    eps[ms] = 1 / sqrt(B_s T),   B_s = (int G df)^2 / int G^2 df,

for B_s T >> 1. The RMS, its square root, has half of it: eps[rms] = 1 / (2 sqrt(B_s T)). A test
engineer who wants a noise-limited RMS (the noise floor of Table 2, Delta-phi of a meter whose
disturbance response is below its noise) to a given eps therefore records at least

    T = 1 / (4 eps^2 B_s).

The PSD shape is the measurement chain's: white sensor noise demodulated and low-passed has the power
response |F(nu)|^2 of the demodulator's low-pass (Eq. 21-24), so B_s is that filter's statistical
bandwidth: for an n = 3 Butterworth of cut-off fc, B_s = (pi fc / 3)^2 / (5 pi fc / 18) = 2 pi fc / 5, so
6.28 Hz for the default 5 Hz filter, which makes eps[rms] = 1.5 % a 177 s record.
"""

from __future__ import annotations

import numpy as np


def statistical_bandwidth_hz(f_hz: np.ndarray, psd: np.ndarray) -> float:
    """Statistical bandwidth B_s = (int G df)^2 / int G^2 df of a one-sided PSD shape [Hz].

    Parameters
    ----------
    f_hz : (n,) array
        Frequencies, increasing [Hz]; fine enough to resolve G.
    psd : (n,) array
        G(f) >= 0 in any unit (only its shape counts), e.g. a filter's power response |H(f)|^2.

    Raises
    ------
    ValueError
        On shapes that differ, non-finite values, a negative G or a G that is zero everywhere.
    """
    f = np.asarray(f_hz, dtype=float)
    g = np.asarray(psd, dtype=float)
    if f.shape != g.shape or f.ndim != 1 or f.size < 2:
        raise ValueError(f"f_hz and psd must be 1-D of one length >= 2, got {f.shape} and {g.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(g))) or np.any(g < 0) or np.any(np.diff(f) <= 0):
        raise ValueError("f_hz must increase and psd be finite and >= 0")
    power = np.trapezoid(g, f)
    if power <= 0:
        raise ValueError("psd is zero everywhere: no bandwidth")
    return float(power**2 / np.trapezoid(g * g, f))


def rms_relative_uncertainty(bandwidth_hz: float, record_s: float) -> float:
    """Normalised random error of an RMS over ``record_s`` [s] of a signal of statistical bandwidth
    ``bandwidth_hz`` [Hz]: eps = 1 / (2 sqrt(B_s T)) [-]."""
    if not (bandwidth_hz > 0 and record_s > 0):
        raise ValueError(f"bandwidth and record length must be positive, got {bandwidth_hz} Hz, {record_s} s")
    return 0.5 / float(np.sqrt(bandwidth_hz * record_s))


def record_length_for_rms_s(relative_uncertainty: float, bandwidth_hz: float) -> float:
    """Record length T = 1 / (4 eps^2 B_s) [s] that measures an RMS to the normalised random error
    ``relative_uncertainty`` eps [-] (one standard deviation), for a signal of statistical bandwidth
    ``bandwidth_hz`` B_s [Hz]."""
    if not (0 < relative_uncertainty < 1 and bandwidth_hz > 0):
        raise ValueError(f"need 0 < eps < 1 and B_s > 0, got eps = {relative_uncertainty}, B_s = {bandwidth_hz} Hz")
    return 1.0 / (4.0 * relative_uncertainty**2 * bandwidth_hz)
