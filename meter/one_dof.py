"""The paper's 1-D reduction (Section 5.1): one mass-spring model of the first Coriolis mode.

"A mass-spring model containing the modal mass and stiffness of the first Coriolis mode", fed with the
translation a_y measured at the origin height z0 where that mode's rotation coupling vanishes
(:func:`meter.origin_shift.zero_crossing_height_m`). For mode i of a mass-normalised
:class:`~meter.modal.ModalModel` with the Coriolis-displacement row phi_i = y_cor_row[i] (Eq. 19), the
modal equation z'' + 2 zeta_i omega_i z' + omega_i^2 z = -F_dis[i, a_y] a_y (Eq. 4, 26) in the physical
coordinate y_cor = phi_i z reads::

    m y'' + c y' + k y = -m_e a_y

    m   = 1 / phi_i^2                    modal mass referred to y_cor [kg]
    k   = m omega_i^2                    modal stiffness [N/m]
    c   = 2 zeta_i omega_i m             modal damping [N s/m]
    m_e = F_dis'[i, a_y] / phi_i         participating mass of the base excitation [kg]

with F_dis' about the shifted origin O' = O + (0, 0, z0); translation columns do not change with the
origin, so m_e is the same at O and O'. The transfer from a_y at O' to y_cor is the single-degree-of-freedom
base-excitation form T(omega) = -m_e / (k - omega^2 m + j omega c). At O' the mode sees no rotation
(F_dis'[i, alpha_Rx] = 0 by construction), so a_y at O' alone drives it; what the reduction leaves out is
every other mode (the quasi-static tails of modes 4 and 8 near f3, for instance) and the rotations'
coupling to them. Its error against the full model is what :func:`estimator.one_dof_error.one_dof_comparison`
measures.

A rigid casing motion (a_O, alpha) gives at O' = O + d the translation a_O + alpha x d
(:func:`rigid_transport`, the same rigid-body law as ``ModalModel.shift_origin``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meter.modal import CASING_AXES, ModalModel
from meter.origin_shift import first_mode_of_type, zero_crossing_height_m

#: Column of the translation that drives the out-of-plane Coriolis modes (Eq. 26).
A_Y = CASING_AXES.index("a_y")


@dataclass(frozen=True)
class OneDofReduction:
    """The single-degree-of-freedom model of one Coriolis mode, in the coordinate y_cor.

    Attributes
    ----------
    mass_kg : float
        Modal mass m = 1/phi^2 referred to y_cor [kg].
    stiffness_n_m : float
        Modal stiffness k = m omega^2 [N/m].
    damping_n_s_m : float
        Modal damping c = 2 zeta omega m [N s/m].
    participating_mass_kg : float
        m_e = F_dis[i, a_y] / phi: y_cor is driven by -m_e a_y [kg] (sign included).
    origin_shift_m : (3,) array
        d = O' - O: where a_y is measured, relative to the full model's origin [m].
    mode : int
        Index (0-based) of the reduced mode in the full model.
    source : str
        Name of the full model.
    """

    mass_kg: float
    stiffness_n_m: float
    damping_n_s_m: float
    participating_mass_kg: float
    origin_shift_m: np.ndarray
    mode: int
    source: str

    @property
    def frequency_hz(self) -> float:
        """Natural frequency sqrt(k/m) / 2 pi [Hz]."""
        return float(np.sqrt(self.stiffness_n_m / self.mass_kg) / (2 * np.pi))

    @property
    def damping_ratio(self) -> float:
        """zeta = c / (2 sqrt(k m)) [-]."""
        return float(self.damping_n_s_m / (2.0 * np.sqrt(self.stiffness_n_m * self.mass_kg)))

    def transfer(self, f_hz) -> np.ndarray:
        """T(f) = y_cor / a_y at O' = -m_e / (k - omega^2 m + j omega c) [m per m/s^2], complex."""
        w = 2 * np.pi * np.asarray(f_hz, dtype=float)
        return -self.participating_mass_kg / (self.stiffness_n_m - w**2 * self.mass_kg + 1j * w * self.damping_n_s_m)

    def as_modal_model(self) -> ModalModel:
        """The reduction as a one-mode :class:`ModalModel` (no drive, y_act row 0), so that Eq. 29 and the
        transmissibility code evaluate it exactly like the full model. Its origin is O' (the full model's
        origin plus ``origin_shift_m``); it takes a_y only."""
        phi = 1.0 / np.sqrt(self.mass_kg)
        f_dis = np.zeros((1, 6))
        f_dis[0, A_Y] = self.participating_mass_kg * phi
        return ModalModel(
            name=f"{self.source}-1dof",
            frequencies_hz=np.array([self.frequency_hz]),
            damping_ratios=np.array([self.damping_ratio]),
            mode_types=("coriolis",),
            c_red_per_kg_s=np.zeros((1, 1)),
            f_dis=f_dis,
            b_act=np.zeros(1),
            gamma_s1=np.array([phi]),
            gamma_s2=np.array([phi]),
            origin_m=np.zeros(3),
        )


def one_dof_reduction(model: ModalModel, mode: int | None = None, origin_shift_m=None) -> OneDofReduction:
    """The 1-D reduction of ``model`` (Section 5.1) at the origin where the mode's rotation term vanishes.

    Parameters
    ----------
    model : ModalModel
        The full model (mass-normalised modes).
    mode : int, optional
        Mode to keep (0-based); default the first Coriolis mode.
    origin_shift_m : (3,) array, optional
        Where a_y is measured relative to ``model.origin_m`` [m]; default (0, 0, z0) with z0 the zero
        crossing of F_dis(mode, alpha_Rx) (:func:`meter.origin_shift.zero_crossing_height_m`), or no shift
        if that column does not depend on the height.
    """
    i = first_mode_of_type(model, "coriolis") if mode is None else int(mode)
    if not 0 <= i < model.n_modes:
        raise ValueError(f"mode must be an index in 0..{model.n_modes - 1}, got {mode!r}")
    phi = float(model.y_cor_row[i])
    if phi == 0.0:
        raise ValueError(f"mode {i} of model {model.name!r} has no Coriolis displacement (y_cor_row = 0)")
    if origin_shift_m is None:
        z0 = zero_crossing_height_m(model, i, "alpha_Rx")
        d = np.array([0.0, 0.0, 0.0 if np.isnan(z0) else z0])
    else:
        d = np.asarray(origin_shift_m, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise ValueError(f"origin_shift_m must be 3 finite numbers [m], got {origin_shift_m!r}")
    m = 1.0 / phi**2
    w = float(model.omega_rad_s[i])
    zeta = float(model.damping_ratios[i])
    return OneDofReduction(
        mass_kg=m,
        stiffness_n_m=m * w**2,
        damping_n_s_m=2.0 * zeta * w * m,
        participating_mass_kg=float(model.f_dis[i, A_Y]) / phi,
        origin_shift_m=d,
        mode=i,
        source=model.name,
    )


def rigid_transport(shift_m) -> np.ndarray:
    """R (6, 6) with a0' = R a0: the casing accelerations about O' = O + d from those about O.

    Translations a' = a + alpha x d (rigid body, no centripetal term: linear small motion), rotations
    unchanged. A cross-spectral matrix transforms as Phi' = R Phi R^T.
    """
    d = np.asarray(shift_m, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)):
        raise ValueError(f"shift_m must be 3 finite numbers [m], got {shift_m!r}")
    r = np.eye(6)
    for k in range(3):
        r[:3, 3 + k] = np.cross(np.eye(3)[k], d)
    return r
