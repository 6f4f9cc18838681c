"""What a designer compares between meter designs (the paper's closing use of Eq. 29): per design the
natural frequencies and mode types, the flow sensitivity S (Eq. 20), the RMS phase and flow error (Eq. 29)
per disturbance with the 1-D reduction beside them (Section 5.1), and the demodulator low-pass's
10-90 % step-response time (how fast the reading follows a flow change).

The flow error sigma / |S| decides, not the phase error: a stiffer tube moves less under a casing
acceleration (lower sigma) but also twists less per unit flow (lower S).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from estimator.one_dof_error import OneDofComparison, one_dof_comparison
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from meter.one_dof import OneDofReduction
from meter.lowpass import LowPassParams, design_sos, response
from meter.modal import CASING_AXES, ModalModel

#: kg/s -> g/h, for the reports of ``bench site`` and ``bench compare`` (SI inside).
G_PER_H_PER_KG_S = 1000.0 * 3600.0

#: Length of the simulated step for :func:`step_response_time_s`, in periods of the cut-off.
STEP_RESPONSE_CUTOFF_PERIODS = 40.0


def step_response_time_s(lowpass: LowPassParams, fs_hz: float) -> float:
    """10-90 % rise time [s] of the digital low-pass's step response (first crossings, linear interpolation).

    The levels are fractions of the filter's DC gain (below 1 for an even-order Chebyshev filter).
    """
    n = int(np.ceil(STEP_RESPONSE_CUTOFF_PERIODS * fs_hz / lowpass.cutoff_hz))
    y = signal.sosfilt(design_sos(lowpass, fs_hz), np.ones(n))
    final = float(np.abs(response(lowpass, np.array([0.0]), fs_hz))[0])
    t = []
    for level in (0.1 * final, 0.9 * final):
        k = int(np.argmax(y >= level))
        if y[k] < level:
            raise ValueError(f"the step response of {lowpass} does not reach {level:.3g} in {n} samples")
        frac = 0.0 if k == 0 else (level - y[k - 1]) / (y[k] - y[k - 1])
        t.append((k - 1 + frac) / fs_hz if k else 0.0)
    return t[1] - t[0]


@dataclass(frozen=True)
class DisturbanceMetrics:
    """Eq. 29 for one design and one disturbance.

    Attributes
    ----------
    name : str
        The disturbance, e.g. ``"vc:VC-C"`` or ``"psd:site.csv"``.
    sigma_rad : float
        RMS phase error [rad].
    flow_error_kg_s : float
        RMS flow error sigma / |S| [kg/s].
    variance_share : dict
        Share of the variance per casing direction (and ``"cross"``) [-].
    one_dof_sigma_rad, one_dof_flow_error_kg_s : float
        The same from the 1-D reduction (same S).
    one_dof_relative_error : float
        sigma_1d / sigma_full - 1 [-].
    """

    name: str
    sigma_rad: float
    flow_error_kg_s: float
    variance_share: dict[str, float]
    one_dof_sigma_rad: float
    one_dof_flow_error_kg_s: float
    one_dof_relative_error: float


@dataclass(frozen=True)
class DesignMetrics:
    """One design's side of the comparison.

    Attributes
    ----------
    model : str
    frequencies_hz : (n,) array
    mode_types : tuple of str
    f3_hz : float
        Drive frequency (the drive mode's natural frequency) [Hz].
    sensitivity_rad_s_per_kg : float
        S used for the flow error [rad s/kg].
    response_time_s : float
        10-90 % step-response time of the demodulator low-pass [s].
    one_dof_mass_kg, one_dof_stiffness_n_m, one_dof_origin_z_m : float
        The 1-D reduction: modal mass and stiffness of the first Coriolis mode and the height of O'
        above the model's origin [kg, N/m, m].
    disturbances : tuple of DisturbanceMetrics
    """

    model: str
    frequencies_hz: np.ndarray
    mode_types: tuple[str, ...]
    f3_hz: float
    sensitivity_rad_s_per_kg: float
    response_time_s: float
    one_dof_mass_kg: float
    one_dof_stiffness_n_m: float
    one_dof_origin_z_m: float
    disturbances: tuple[DisturbanceMetrics, ...]


def disturbance_metrics(
    model: ModalModel,
    name: str,
    f_hz,
    phi,
    params: PhaseErrorParams,
    lowpass: LowPassParams | None,
    *,
    flow_kg_s: float = 0.0,
    sensitivity_rad_s_per_kg: float | None = None,
    reduction: OneDofReduction | None = None,
) -> tuple[DisturbanceMetrics, OneDofComparison]:
    """Eq. 29 (full model, the whole cross-spectrum) and the 1-D reduction beside it for one disturbance.

    The one evaluation ``bench site`` and ``bench compare`` share, so both give the same numbers for the
    same site and design.

    Parameters
    ----------
    model : ModalModel
    name : str
        The disturbance's name for the report.
    f_hz, phi
        As :func:`estimator.rms_error.rms_phase_error`: (6, nf) auto-spectra or the (6, 6, nf) cross-spectral
        matrix of a0 about the model's origin.
    params : PhaseErrorParams
    lowpass : LowPassParams or None
    flow_kg_s : float
        Mass flow [kg/s].
    sensitivity_rad_s_per_kg : float, optional
        S for the flow error; default the model's own (Eq. 20 at f3 and ``flow_kg_s``).
    reduction : OneDofReduction, optional
        The 1-D reduction if the caller has it (it depends on the model only).

    Returns
    -------
    metrics : DisturbanceMetrics
    comparison : OneDofComparison
        With the full model's :class:`estimator.rms_error.PhaseErrorResult` (``comparison.full``: densities
        for budgets and plots) and the reduction's.
    """
    full = rms_phase_error(model, f_hz, phi, params, lowpass, flow_kg_s=flow_kg_s,
                           sensitivity_rad_s_per_kg=sensitivity_rad_s_per_kg)
    cmp = one_dof_comparison(model, f_hz, phi, params, lowpass, flow_kg_s=flow_kg_s, full=full, reduction=reduction)
    var = full.variance_rad2
    share = {axis: (float(full.per_direction_rad2[i] / var) if var > 0 else 0.0) for i, axis in enumerate(CASING_AXES)}
    share["cross"] = float(full.cross_rad2 / var) if var > 0 else 0.0
    metrics = DisturbanceMetrics(
        name=name, sigma_rad=full.sigma_rad, flow_error_kg_s=full.flow_error_kg_s, variance_share=share,
        one_dof_sigma_rad=cmp.reduced.sigma_rad, one_dof_flow_error_kg_s=cmp.reduced.flow_error_kg_s,
        one_dof_relative_error=cmp.relative_error,
    )
    return metrics, cmp


def design_metrics(
    model: ModalModel,
    disturbances: Sequence[tuple[str, np.ndarray, np.ndarray]],
    params: PhaseErrorParams,
    lowpass: LowPassParams,
    *,
    flow_kg_s: float = 0.0,
    sensitivity_rad_s_per_kg: float | None = None,
) -> DesignMetrics:
    """The comparison metrics of one design.

    Parameters
    ----------
    model : ModalModel
        The design (or the instrument as built).
    disturbances : sequence of (name, f_hz, phi)
        Casing-acceleration spectra about the model's origin, as :func:`estimator.rms_error.rms_phase_error`
        takes them.
    params : PhaseErrorParams
    lowpass : LowPassParams
        The demodulator's low-pass.
    flow_kg_s : float
        Mass flow [kg/s] (C_red couples the modes).
    sensitivity_rad_s_per_kg : float, optional
        S that turns the phase into a flow; default the model's own (Eq. 20 at f3). An as-built instrument
        divides by its nominal design's S, which the caller passes.
    """
    if not disturbances:
        raise ValueError("design_metrics needs at least one disturbance")
    rows = []
    s = float("nan")
    f3 = float("nan")
    red = None
    for name, f_hz, phi in disturbances:
        row, cmp = disturbance_metrics(model, name, f_hz, phi, params, lowpass, flow_kg_s=flow_kg_s,
                                       sensitivity_rad_s_per_kg=sensitivity_rad_s_per_kg, reduction=red)
        red = cmp.reduction
        s, f3 = cmp.full.sensitivity_rad_s_per_kg, cmp.full.f3_hz
        rows.append(row)
    assert red is not None
    return DesignMetrics(
        model=model.name, frequencies_hz=model.frequencies_hz.copy(), mode_types=model.mode_types, f3_hz=f3,
        sensitivity_rad_s_per_kg=s, response_time_s=step_response_time_s(lowpass, params.sample_rate_hz),
        one_dof_mass_kg=red.mass_kg, one_dof_stiffness_n_m=red.stiffness_n_m,
        one_dof_origin_z_m=float(red.origin_shift_m[2]), disturbances=tuple(rows),
    )
