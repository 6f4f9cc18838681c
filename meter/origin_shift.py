"""Where the casing motion is imposed: F_dis(mode, column) against the origin height z (Section 5.1, Fig. 11b).

Shifting the casing origin up by z (``ModalModel.shift_origin([0, 0, z])``) leaves the translation columns
of F_dis unchanged and changes each rotation column by a multiple of a translation column; for alpha_Rx,
F'(i, Rx) = F(i, Rx) + z F(i, y). The coupling of a rotation to a mode is therefore linear in z and has one
zero crossing, z0 = -F(i, Rx) / (dF(i, Rx)/dz); for the paper's model and the first Coriolis mode
z0 = 7e-5 / 7.03e-3 m = 10 mm, z0/h = 0.4 with h = 25 mm. Measuring a_y at that height is then enough to
predict the Coriolis displacement of mode 1 (the paper's 1-D reading).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meter.modal import CASING_AXES, ModalModel
from paramdoc import documented, param


@documented
@dataclass(frozen=True)
class OriginSweepParams:
    """Range of the origin sweep of Fig. 11b (the paper's crossing: z/h ~ 0.4)."""

    z_over_h_min: float = param(0.0, "-", "Lowest origin height z of the sweep, in units of the window height h.")
    z_over_h_max: float = param(1.0, "-", "Highest origin height z of the sweep, in units of h.")
    n_points: int = param(101, "-", "Number of sweep points (>= 2).")
    def __post_init__(self) -> None:
        for name in ("z_over_h_min", "z_over_h_max"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)}")
        if not self.z_over_h_max > self.z_over_h_min:
            raise ValueError(f"z_over_h_max ({self.z_over_h_max}) must exceed z_over_h_min ({self.z_over_h_min})")
        if not (isinstance(self.n_points, int) and self.n_points >= 2):
            raise ValueError(f"n_points must be an integer >= 2, got {self.n_points!r}")


@dataclass(frozen=True)
class OriginSweep:
    """F_dis(mode, column) against the origin height.

    Attributes
    ----------
    z_m : (nz,) array
        Origin height z above the model's current origin [m].
    z_over_h : (nz,) array
        z / h, h = ``model.window_height_m``.
    f_dis : (nz,) array
        F_dis(mode, column) about the shifted origin [kg^0.5 m per rad/s^2 for rotation columns].
    mode, column : int
        Mode index (0-based) and column index (:data:`meter.modal.CASING_AXES`).
    zero_crossing_m, zero_crossing_over_h : float
        Height where F_dis(mode, column) = 0 (exact: the dependence is linear in z); NaN if the column
        does not depend on z (translation columns, or no coupling to the lever-arm translation).
    """

    z_m: np.ndarray
    z_over_h: np.ndarray
    f_dis: np.ndarray
    mode: int
    column: int
    zero_crossing_m: float
    zero_crossing_over_h: float


def first_mode_of_type(model: ModalModel, mode_type: str = "coriolis") -> int:
    """Index (0-based) of the first mode of ``mode_type`` (default: the first Coriolis mode)."""
    for i, t in enumerate(model.mode_types):
        if t == mode_type:
            return i
    raise ValueError(f"model {model.name!r} has no mode of type {mode_type!r}; mode_types = {model.mode_types}")


def _column(column: str | int) -> int:
    if isinstance(column, str):
        if column not in CASING_AXES:
            raise ValueError(f"column must be one of {CASING_AXES}, got {column!r}")
        return CASING_AXES.index(column)
    if not (isinstance(column, int | np.integer) and 0 <= column < 6):
        raise ValueError(f"column index must be in 0..5, got {column!r}")
    return int(column)


def f_dis_at_height(model: ModalModel, z_m, mode: int, column: str | int = "alpha_Rx") -> np.ndarray:
    """F_dis(mode, column) about the origin shifted up by each z in ``z_m`` [m], via ``shift_origin``."""
    c = _column(column)
    z = np.atleast_1d(np.asarray(z_m, dtype=float))
    if z.ndim != 1 or not np.all(np.isfinite(z)):
        raise ValueError("z_m must be a finite 1-D array of heights [m]")
    if not 0 <= mode < model.n_modes:
        raise ValueError(f"mode must be an index in 0..{model.n_modes - 1}, got {mode!r}")
    return np.array([model.shift_origin([0.0, 0.0, zi]).f_dis[mode, c] for zi in z])


def zero_crossing_height_m(model: ModalModel, mode: int, column: str | int = "alpha_Rx") -> float:
    """Origin height z0 [m] where F_dis(mode, column) vanishes; NaN if it does not depend on z."""
    f0, f1 = f_dis_at_height(model, [0.0, 1.0], mode, column)
    slope = f1 - f0  # per metre; exact, F_dis is linear in the shift
    if slope == 0:
        return float("nan")
    return float(-f0 / slope)


def origin_sweep(
    model: ModalModel,
    params: OriginSweepParams,
    mode: int | None = None,
    column: str | int = "alpha_Rx",
) -> OriginSweep:
    """Fig. 11b: F_dis(mode, column) for origin heights z/h in the range of ``params``.

    Parameters
    ----------
    model : ModalModel
        Needs a finite ``window_height_m`` (h).
    params : OriginSweepParams
    mode : int, optional
        Mode index; default the first Coriolis mode.
    column : str or int
        Casing axis, default ``"alpha_Rx"``.
    """
    h = float(model.window_height_m)
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"model {model.name!r} has no window height h (window_height_m = {h})")
    m = first_mode_of_type(model, "coriolis") if mode is None else int(mode)
    c = _column(column)
    z_over_h = np.linspace(params.z_over_h_min, params.z_over_h_max, params.n_points)
    z = z_over_h * h
    z0 = zero_crossing_height_m(model, m, c)
    return OriginSweep(
        z_m=z,
        z_over_h=z_over_h,
        f_dis=f_dis_at_height(model, z, m, c),
        mode=m,
        column=c,
        zero_crossing_m=z0,
        zero_crossing_over_h=z0 / h,
    )
