"""The demodulator low-pass trade-off at a site: RMS error (Eq. 29) against each filter's response time.

A narrower or steeper low-pass L (Eq. 21-24) rejects more of the casing vibration around f3 but makes the
flow reading slower. For every (order, cut-off) of :class:`FilterTradeoffParams` this module evaluates

* Eq. 29 with the site's full cross-spectrum, the same fine grid and interpolation as
  :func:`estimator.rms_error.rms_phase_error`, with T(g) Phi(g) T(g)^H computed once on the union of the
  filters' grids and only the demodulation weight W(g) changing between filters;
* the 10-90 % step-response time of the digital filter the instrument runs at the demodulator's sample
  rate (:func:`estimator.design_metrics.step_response_time_s`, shared with ``bench compare``): a step of
  the true flow reaches the reading through L, so this is the meter's response time.

:func:`best_filter` names the filter with the lowest RMS flow error whose response time does not exceed a
limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

from estimator.design_metrics import step_response_time_s
from estimator.rms_error import PhaseErrorParams, integration_grid
from estimator.transmissibility import CasingTransfer, demodulation_weight, drive_frequency_hz
from meter.lowpass import FILTER_KINDS, LowPassParams
from meter.modal import ModalModel
from paramdoc import documented, param

@documented
@dataclass(frozen=True)
class FilterTradeoffParams:
    """Candidate demodulator low-pass filters of the site trade-off (``[site.tradeoff]``)."""

    kind: str = param("butter", "", 'Filter family of the candidates: "butter", "bessel" or "cheby1".')
    orders: tuple[int, ...] = param((1, 2, 3, 4), "-", "Filter orders tried (1-8).")
    cutoffs_hz: tuple[float, ...] = param(
        (1.0, 2.0, 5.0, 10.0, 20.0), "Hz", "Cut-off frequencies tried (each below the drive frequency)."
    )
    ripple_db: float = param(0.5, "dB", "Pass-band ripple of cheby1 candidates.")

    def __post_init__(self) -> None:
        if self.kind not in FILTER_KINDS:
            raise ValueError(f"kind must be one of {FILTER_KINDS}, got {self.kind!r}")
        orders, cutoffs = tuple(self.orders), tuple(self.cutoffs_hz)
        if not orders or not all(isinstance(o, int) and 1 <= o <= 8 for o in orders):
            raise ValueError(f"orders must be integers in 1..8, got {self.orders!r}")
        if not cutoffs or not all(np.isfinite(c) and c > 0 for c in cutoffs):
            raise ValueError(f"cutoffs_hz must be positive, got {self.cutoffs_hz!r}")
        object.__setattr__(self, "orders", orders)
        object.__setattr__(self, "cutoffs_hz", tuple(float(c) for c in cutoffs))

    def candidates(self) -> list[LowPassParams]:
        """Every (order, cut-off) as a :class:`meter.lowpass.LowPassParams`."""
        return [LowPassParams(kind=self.kind, order=o, cutoff_hz=c, ripple_db=self.ripple_db)
                for o in self.orders for c in self.cutoffs_hz]


@dataclass(frozen=True)
class TradeoffRow:
    """One candidate filter at the site.

    Attributes
    ----------
    lowpass : LowPassParams
    sigma_rad : float
        Eq. 29 RMS phase error [rad].
    flow_error_kg_s : float
        sigma / |S| [kg/s].
    rise_time_s : float
        10-90 % step-response time [s].
    """

    lowpass: LowPassParams
    sigma_rad: float
    flow_error_kg_s: float
    rise_time_s: float


def filter_tradeoff(
    model: ModalModel,
    f_hz,
    phi,
    params: PhaseErrorParams,
    tradeoff: FilterTradeoffParams,
    sensitivity_rad_s_per_kg: float,
    *,
    f3_hz: float | None = None,
    flow_kg_s: float = 0.0,
) -> list[TradeoffRow]:
    """Eq. 29 and the rise time of every candidate of ``tradeoff`` for the site spectrum ``phi``.

    Parameters
    ----------
    f_hz : (nf,) array
        PSD grid [Hz].
    phi : (6, 6, nf) or (6, nf) array
        Site cross-spectral matrix (or independent auto-spectra) of a0, as in ``rms_phase_error``.
    sensitivity_rad_s_per_kg : float
        S of Eq. 20 [rad s/kg].
    """
    f = np.asarray(f_hz, dtype=float)
    p = np.asarray(phi)
    if p.shape == (6, f.size):
        p = np.einsum("ik,ij->ijk", p, np.eye(6))
    if p.shape != (6, 6, f.size):
        raise ValueError(f"phi must have shape (6, {f.size}) or (6, 6, {f.size}), got {p.shape}")
    f3 = drive_frequency_hz(model) if f3_hz is None else float(f3_hz)
    candidates = tradeoff.candidates()
    for lp in candidates:
        if lp.cutoff_hz >= f3:
            raise ValueError(f"trade-off cut-off {lp.cutoff_hz} Hz is not below the drive frequency {f3:.3f} Hz")
    transfer = CasingTransfer(model, flow_kg_s, "act_cor")
    g = np.unique(np.concatenate([
        integration_grid(f[0], f[-1], transfer, params.grid, f3, c, f) for c in tradeoff.cutoffs_hz]))
    t = transfer(g)[1]
    p_g = np.empty((6, 6, g.size), dtype=complex)
    for i in range(6):
        for j in range(i, 6):
            p_g[i, j] = np.interp(g, f, p[i, j].real, left=0.0, right=0.0) + 1j * np.interp(
                g, f, p[i, j].imag, left=0.0, right=0.0)
            p_g[j, i] = np.conj(p_g[i, j])
    q = np.einsum("im,ijm,jm->m", t, p_g, np.conj(t)).real  # T Phi T^H on the grid
    rows = []
    for lp in candidates:
        w = (2.0 / params.drive_amplitude_m) ** 2 * demodulation_weight(
            g, f3, lp, params.sample_rate_hz, params.sidebands)
        sigma = float(np.sqrt(max(trapezoid(w * q, g), 0.0)))
        s = float(sensitivity_rad_s_per_kg)
        rows.append(TradeoffRow(lowpass=lp, sigma_rad=sigma,
                                flow_error_kg_s=float("inf") if s == 0 else sigma / abs(s),
                                rise_time_s=step_response_time_s(lp, params.sample_rate_hz)))
    return rows


def best_filter(rows: list[TradeoffRow], response_time_limit_s: float) -> TradeoffRow | None:
    """The row with the lowest RMS flow error among those with ``rise_time_s <= limit``; None if none."""
    ok = [r for r in rows if r.rise_time_s <= response_time_limit_s]
    return min(ok, key=lambda r: r.flow_error_kg_s) if ok else None

