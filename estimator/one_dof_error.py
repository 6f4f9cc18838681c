"""Eq. 29 with the paper's 1-D reduction beside the full model (Section 5.1), and its error.

The full model takes the six casing accelerations about its own origin O; the reduction
(:mod:`meter.one_dof`) takes a_y at O' = O + d, the height where the first Coriolis mode's rotation term
vanishes. The same disturbance is moved to O' rigidly (Phi' = R Phi R^T, :func:`meter.one_dof.rigid_transport`)
and the reduction sees Phi'_{a_y a_y} only. Both go through :func:`estimator.rms_error.rms_phase_error`
with the same drive frequency, low-pass and sensitivity S (the reduction has no drive of its own), so the
relative error sigma_1d / sigma_full - 1 is the reduction's alone.

This is the function ``bench site`` and ``bench compare`` both call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.rms_error import PhaseErrorParams, PhaseErrorResult, rms_phase_error
from meter.lowpass import LowPassParams
from meter.modal import ModalModel
from meter.one_dof import A_Y, OneDofReduction, one_dof_reduction, rigid_transport


@dataclass(frozen=True)
class OneDofComparison:
    """Eq. 29 on the full model and on its 1-D reduction, for one disturbance.

    Attributes
    ----------
    reduction : OneDofReduction
    full : PhaseErrorResult
        The full model (all modes, all six directions, about O).
    reduced : PhaseErrorResult
        The 1-D reduction (a_y at O'), same f3, low-pass and S.
    a_y_psd_at_origin : (nf,) array
        Phi'_{a_y a_y} at O' [(m/s^2)^2/Hz] that the reduction was fed.
    """

    reduction: OneDofReduction
    full: PhaseErrorResult
    reduced: PhaseErrorResult
    a_y_psd_at_origin: np.ndarray

    @property
    def relative_error(self) -> float:
        """sigma_1d / sigma_full - 1 [-] (the same for the flow error: one S for both)."""
        return float(self.reduced.sigma_rad / self.full.sigma_rad - 1.0) if self.full.sigma_rad > 0 else float("nan")


def a_y_psd_at(f_hz, phi, shift_m) -> np.ndarray:
    """Phi'_{a_y a_y} (nf,) at O + d from a (6, nf) auto-spectrum (independent directions) or a
    (6, 6, nf) cross-spectral matrix about O [(m/s^2)^2/Hz]."""
    p = np.asarray(phi)
    nf = np.asarray(f_hz).size
    row = rigid_transport(shift_m)[A_Y]  # a_y' = row . a0
    if p.shape == (6, nf):
        return np.einsum("i,if->f", row**2, np.asarray(p, dtype=float))
    if p.shape == (6, 6, nf):
        return np.einsum("i,ijf,j->f", row, p, row).real
    raise ValueError(f"phi must have shape (6, {nf}) or (6, 6, {nf}), got {p.shape}")


def one_dof_comparison(
    model: ModalModel,
    f_hz,
    phi,
    params: PhaseErrorParams,
    lowpass: LowPassParams | None,
    *,
    flow_kg_s: float = 0.0,
    full: PhaseErrorResult | None = None,
    reduction: OneDofReduction | None = None,
) -> OneDofComparison:
    """Eq. 29 on ``model`` and on its 1-D reduction for the disturbance (f_hz, phi) about ``model``'s origin.

    Parameters
    ----------
    model : ModalModel
    f_hz, phi
        As :func:`estimator.rms_error.rms_phase_error`: (6, nf) auto-spectra or a (6, 6, nf) Hermitian
        cross-spectral matrix [(m/s^2)^2/Hz, (rad/s^2)^2/Hz].
    params : PhaseErrorParams
    lowpass : LowPassParams or None
    flow_kg_s : float
        Mass flow [kg/s].
    full : PhaseErrorResult, optional
        The full model's result for the same input, if the caller has it (saves one evaluation).
    reduction : OneDofReduction, optional
        Default :func:`meter.one_dof.one_dof_reduction` (first Coriolis mode at its zero-crossing height).
    """
    red = one_dof_reduction(model) if reduction is None else reduction
    if full is None:
        full = rms_phase_error(model, f_hz, phi, params, lowpass, flow_kg_s=flow_kg_s)
    p_y = a_y_psd_at(f_hz, phi, red.origin_shift_m)
    phi_1d = np.zeros((6, p_y.size))
    phi_1d[A_Y] = np.maximum(p_y, 0.0)  # rounding can leave -1e-30 where the input is zero
    reduced = rms_phase_error(
        red.as_modal_model(), f_hz, phi_1d, params, lowpass,
        f3_hz=full.f3_hz,
        sensitivity_rad_s_per_kg=full.sensitivity_rad_s_per_kg,
    )
    return OneDofComparison(reduction=red, full=full, reduced=reduced, a_y_psd_at_origin=p_y)
