"""Table 2's test design: the multi-sine line grid from the nominal model, and whole-period run lengths.

A test engineer designs the test from the design: the line spacing 1 / T is chosen so that at least
``lines_per_bandwidth`` lines fall in the narrowest half-power bandwidth 2 zeta_i f_i of the NOMINAL
model's modes within the excited band (never the as-built truth). The measured part of a run (after the
drive's start-up transient) is then rounded up to a whole number of periods, and lasts at least the
record that measures a noise-limited RMS to ``rms_uncertainty`` (:func:`noise_limited_record_s`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.experiment_params import Table2Params
from estimator.rms_uncertainty import record_length_for_rms_s, statistical_bandwidth_hz
from meter.lowpass import LowPassParams, response
from meter.modal import ModalModel

#: Relative tolerance for "a whole number" of samples or lines.
GRID_TOL = 1e-9


@dataclass(frozen=True)
class LineGrid:
    """The multi-sine lines of Table 2.

    Attributes
    ----------
    period_s : float
        Period T [s]; the line spacing is 1 / T.
    f_min_hz, f_max_hz : float
        First and last line [Hz].
    narrowest_bandwidth_hz : float
        2 zeta_i f_i of the nominal model's narrowest mode in the band [Hz].
    narrowest_mode : int
        Its mode number (1-based).
    """

    period_s: float
    f_min_hz: float
    f_max_hz: float
    narrowest_bandwidth_hz: float
    narrowest_mode: int

    @property
    def spacing_hz(self) -> float:
        return 1.0 / self.period_s

    @property
    def lines_per_bandwidth(self) -> float:
        """Lines per narrowest half-power bandwidth (any interval that wide holds at least the floor)."""
        return self.narrowest_bandwidth_hz * self.period_s

    def frequencies_hz(self) -> np.ndarray:
        n = int(round((self.f_max_hz - self.f_min_hz) * self.period_s)) + 1
        return self.f_min_hz + np.arange(n) / self.period_s

    def period_samples(self, fs_hz: float) -> int:
        n = self.period_s * fs_hz
        if abs(n - round(n)) > GRID_TOL * n:
            raise ValueError(f"experiments.table2: period {self.period_s} s x fs {fs_hz} Hz is not a whole "
                             f"number of samples")
        return int(round(n))

    def bins(self) -> np.ndarray:
        """Line k at bin k of a one-period DFT."""
        return np.rint(self.frequencies_hz() * self.period_s).astype(int)


def design_line_grid(params: Table2Params, nominal: ModalModel) -> LineGrid:
    """The line grid of Table 2's multi-sine from the nominal model (module docstring).

    Raises
    ------
    ValueError
        No mode of the model in the band, or lines that do not fall on the period's grid.
    """
    f = np.asarray(nominal.frequencies_hz, dtype=float)
    bw = 2.0 * np.asarray(nominal.damping_ratios, dtype=float) * f
    inside = (f >= params.f_min_hz) & (f <= params.f_max_hz)
    if not np.any(inside):
        raise ValueError(f"experiments.table2: no mode of model {nominal.name!r} within "
                         f"[{params.f_min_hz}, {params.f_max_hz}] Hz to design the line grid from")
    k = int(np.flatnonzero(inside)[np.argmin(bw[inside])])
    if params.period_s > 0:
        period = float(params.period_s)
    else:
        period = float(math.ceil(params.lines_per_bandwidth / bw[k] - GRID_TOL))
    for name in ("f_min_hz", "f_max_hz"):
        cycles = getattr(params, name) * period
        if abs(cycles - round(cycles)) > GRID_TOL * max(cycles, 1.0):
            raise ValueError(f"experiments.table2.{name} = {getattr(params, name)} Hz is not a multiple of "
                             f"the line spacing 1/{period:g} Hz")
    return LineGrid(period, float(params.f_min_hz), float(params.f_max_hz), float(bw[k]), k + 1)


def measured_periods(measured_s: float, period_s: float) -> int:
    """Whole periods covering ``measured_s`` [s]: rounded up, at least one."""
    return max(1, math.ceil(measured_s / period_s - GRID_TOL))


def noise_limited_record_s(relative_uncertainty: float, lowpass: LowPassParams, fs_hz: float) -> float:
    """Record length [s] that measures the RMS of demodulated white noise to the normalised random error
    ``relative_uncertainty`` (0: no minimum, 0 s).

    The noise floor's Delta-phi is white sensor noise through the demodulator, so its PSD has the shape
    of the low-pass's power response |F(nu)|^2; its statistical bandwidth sets the record
    (:func:`estimator.rms_uncertainty.record_length_for_rms_s`). Only the filter's design enters, which
    the test engineer knows before the test.
    """
    if relative_uncertainty == 0:
        return 0.0
    # Out to 40 cut-offs (or Nyquist), at 2000 points per cut-off: the bandwidth to ~1e-6.
    f_top = min(40.0 * lowpass.cutoff_hz, fs_hz / 2)
    f = np.linspace(0.0, f_top, int(2000 * f_top / lowpass.cutoff_hz) + 1)
    power = np.abs(response(lowpass, f, fs_hz)) ** 2
    return record_length_for_rms_s(relative_uncertainty, statistical_bandwidth_hz(f, power))
