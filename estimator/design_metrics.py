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

from estimator.one_dof_error import one_dof_comparison
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from meter.lowpass import LowPassParams, design_sos, response
from meter.modal import CASING_AXES, ModalModel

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


def design_metrics(
    model: ModalModel,
    disturbances: Sequence[tuple[str, np.ndarray, np.ndarray]],
    params: PhaseErrorParams,
    lowpass: LowPassParams,
    *,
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
        full = rms_phase_error(model, f_hz, phi, params, lowpass, sensitivity_rad_s_per_kg=sensitivity_rad_s_per_kg)
        cmp = one_dof_comparison(model, f_hz, phi, params, lowpass, full=full, reduction=red)
        red = cmp.reduction
        s, f3 = full.sensitivity_rad_s_per_kg, full.f3_hz
        var = full.variance_rad2
        share = {axis: (float(full.per_direction_rad2[i] / var) if var > 0 else 0.0) for i, axis in enumerate(CASING_AXES)}
        share["cross"] = float(full.cross_rad2 / var) if var > 0 else 0.0
        rows.append(DisturbanceMetrics(
            name=name, sigma_rad=full.sigma_rad, flow_error_kg_s=full.flow_error_kg_s, variance_share=share,
            one_dof_sigma_rad=cmp.reduced.sigma_rad, one_dof_flow_error_kg_s=cmp.reduced.flow_error_kg_s,
            one_dof_relative_error=cmp.relative_error,
        ))
    assert red is not None
    return DesignMetrics(
        model=model.name, frequencies_hz=model.frequencies_hz.copy(), mode_types=model.mode_types, f3_hz=f3,
        sensitivity_rad_s_per_kg=s, response_time_s=step_response_time_s(lowpass, params.sample_rate_hz),
        one_dof_mass_kg=red.mass_kg, one_dof_stiffness_n_m=red.stiffness_n_m,
        one_dof_origin_z_m=float(red.origin_shift_m[2]), disturbances=tuple(rows),
    )
