"""Programs of controlled multi-sine runs: line grid, per-realisation casing targets, periodic structure.

A program says *what* the controller must reach; :class:`vibration_control.controller.Controller` decides
how (pre-test, ramp, corrections). Two kinds:

* :func:`table2_program`: one random-phase multi-sine realisation on a fine line grid (Table 2 of the
  paper, Section 4.3: 1-550 Hz), controlled to converge and then held for ``measured_periods`` whole
  periods;
* :func:`broadband_program`: a periodic orthogonal multi-sine in *casing* space, realisations
  r = 0 .. R-1 with targets ``T_r = diag(A) Phi_r`` (``Phi_r`` the orthogonal phases of
  :func:`estimator.multisine.orthogonal_phases`), each ``transient_periods`` (corrections allowed)
  followed by ``measured_periods`` (drive frozen, so that the FRF estimator sees periodic data).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.multisine import orthogonal_phases
from vibration_control.spec import DIRECTIONS, ControlSpec, LineGrid


@dataclass(frozen=True, eq=False)
class MultisineProgram:
    """A controlled multi-sine run.

    Attributes
    ----------
    spec : ControlSpec
        Targets, bands and limits.
    grid : LineGrid
        Lines of the run (period N, bins).
    targets : ndarray, shape (R, 6, n_lines), complex
        Full-level casing line amplitudes of every realisation [m/s^2, rad/s^2] (peak, see
        :mod:`vibration_control.spec`).
    transient_periods : int
        Periods at the start of every realisation in which the drive may still be corrected [-]; 0: the
        realisation's measured periods start once the controller's settling time has passed.
    measured_periods : int
        Periods per realisation with the drive frozen [-].
    kind : str
        ``"table2"`` or ``"broadband"``.
    """

    spec: ControlSpec
    grid: LineGrid
    targets: np.ndarray
    transient_periods: int
    measured_periods: int
    kind: str

    def __post_init__(self) -> None:
        t = np.asarray(self.targets)
        if t.ndim != 3 or t.shape[1] != len(DIRECTIONS) or t.shape[2] != self.grid.bins.size:
            raise ValueError(f"targets must have shape (R, 6, {self.grid.bins.size}), got {t.shape}")
        if not np.any(np.abs(t) > 0, axis=(0, 1)).any():
            raise ValueError("the targets are zero on every line: the spec's PSD misses the line grid")
        for name in ("transient_periods", "measured_periods"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
        if self.measured_periods < 1:
            raise ValueError("measured_periods must be at least 1")

    @property
    def n_realisations(self) -> int:
        return self.targets.shape[0]

    @property
    def target_power(self) -> np.ndarray:
        """Full-level target line powers ``|T|^2`` (6, n_lines), the same in every realisation."""
        return np.abs(self.targets[0]) ** 2


def table2_program(spec: ControlSpec, grid: LineGrid, measured_periods: int, seed: int) -> MultisineProgram:
    """One random-phase realisation (independent phases per direction and line) held ``measured_periods``.

    Parameters
    ----------
    spec : ControlSpec
        Target PSDs per direction; the line amplitudes are ``sqrt(2 G df)`` on ``grid``.
    grid : LineGrid
        The run's lines (e.g. 1-550 Hz at 0.05 Hz: three lines in the Coriolis mode's half-power band).
    measured_periods : int
        Whole periods recorded once the controller has converged [-].
    seed : int
        Seed of the random phases.
    """
    amp = spec.line_amplitudes(grid.f_hz, grid.df_hz)
    phase = np.exp(2j * np.pi * np.random.default_rng(seed).random(amp.shape))
    return MultisineProgram(spec, grid, (amp * phase)[None], 0, measured_periods, "table2")


def broadband_program(spec: ControlSpec, grid: LineGrid, n_realisations: int, transient_periods: int,
                      measured_periods: int, seed: int) -> MultisineProgram:
    """A periodic orthogonal multi-sine in casing space (Pintelon and Schoukens' multiple experiment).

    Parameters
    ----------
    spec : ControlSpec
        Target PSDs per direction.
    grid : LineGrid
        The run's lines (e.g. 25-640 Hz at 0.5 Hz).
    n_realisations : int
        Phase realisations R (>= 6 for the six casing inputs to separate).
    transient_periods : int
        Periods per realisation discarded by the FRF estimator; the controller corrects in them.
    measured_periods : int
        Periods per realisation used by the FRF estimator (drive frozen) [-].
    seed : int
        Seed of the orthogonal random phases.
    """
    if isinstance(n_realisations, bool) or not isinstance(n_realisations, int) or n_realisations < len(DIRECTIONS):
        raise ValueError(f"n_realisations must be an integer >= 6 (six inputs to separate), got {n_realisations!r}")
    amp = spec.line_amplitudes(grid.f_hz, grid.df_hz)
    phi = orthogonal_phases(len(DIRECTIONS), grid.bins.size, n_realisations, np.random.default_rng(seed))
    return MultisineProgram(spec, grid, amp[None] * phi, transient_periods, measured_periods, "broadband")
