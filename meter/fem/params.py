"""Parameters of the tube-window FEM, with their defaults (calibrated to Table 1 by scripts/calibrate_fem.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from paramdoc import documented, param, table


def _positive(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")


@documented
@dataclass(frozen=True)
class GeometryParams:
    """Centre-line geometry of the loop (Fig. 2), see :mod:`meter.fem.geometry`."""

    width_m: float = param(0.0453686, "m", "Distance W between the centre lines of the two legs.")
    height_m: float = param(0.0143585, "m", "Height H of the top's centre line above the window's bottom (z = 0).")
    corner_radius_m: float = param(0.00409903, "m", "Bend radius R of every corner.")
    foot_length_m: float = param(
        0.0221739, "m",
        "Horizontal bottom part b from each fixation stub out to the lower corner; 0 = no foot. W/2 - b is "
        "the half gap between the two stubs at the middle of the bottom.",
    )
    stub_length_m: float = param(
        0.00465781, "m",
        "Length L_s of the vertical stub from each clamp (zeta = 0 and 1) up to the window's bottom z = 0; "
        "0 = no stub.",
    )
    sensor_x_m: float = param(
        0.0103134, "m",
        "Half distance x_s of the sensor points s1 (x < 0, upstream) and s2 from the twist axis, on the top.",
    )
    actuator_x_m: float = param(
        0.0111383, "m", "Half distance x_a of the actuator points act1, act2 on the top; r_M = 2 x_a (Eq. 6)."
    )
    def __post_init__(self) -> None:
        _positive(self, "width_m", "height_m", "corner_radius_m", "sensor_x_m", "actuator_x_m")
        _non_negative(self, "foot_length_m", "stub_length_m")
        top_straight = 0.5 * self.width_m - self.corner_radius_m
        for name in ("sensor_x_m", "actuator_x_m"):
            if getattr(self, name) >= top_straight:
                raise ValueError(
                    f"{name} = {getattr(self, name)} m must lie on the straight top (< W/2 - R = {top_straight} m)"
                )
        if self.foot_length_m > 0.5 * self.width_m:
            raise ValueError(f"foot_length_m = {self.foot_length_m} m exceeds half the width")


@documented
@dataclass(frozen=True)
class TubeParams:
    """Tube cross-section and material: a thin-walled circular stainless-steel tube (AISI 316-like, chosen, not fitted)."""

    outer_diameter_m: float = param(0.0005, "m", "Outer diameter D; inner diameter D - 2 t.")
    wall_thickness_m: float = param(0.0001, "m", "Wall thickness t.")
    youngs_modulus_pa: float = param(193e9, "Pa", "Young's modulus E.")
    density_kg_m3: float = param(8000.0, "kg/m^3", "Tube material density rho.")
    poisson_ratio: float = param(0.3, "-", "Poisson's ratio nu; shear modulus G = E / (2 (1 + nu)).")
    def __post_init__(self) -> None:
        _positive(self, "outer_diameter_m", "wall_thickness_m", "youngs_modulus_pa", "density_kg_m3")
        if not 2.0 * self.wall_thickness_m < self.outer_diameter_m:
            raise ValueError(f"wall_thickness_m = {self.wall_thickness_m} m leaves no bore")
        if not (isinstance(self.poisson_ratio, int | float) and -1.0 < self.poisson_ratio < 0.5):
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {self.poisson_ratio!r}")

    @property
    def inner_diameter_m(self) -> float:
        return self.outer_diameter_m - 2.0 * self.wall_thickness_m

    @property
    def area_m2(self) -> float:
        """Wall cross-section A [m^2]."""
        return 0.25 * math.pi * (self.outer_diameter_m**2 - self.inner_diameter_m**2)

    @property
    def bore_area_m2(self) -> float:
        """Inner (fluid) cross-section A_i [m^2]."""
        return 0.25 * math.pi * self.inner_diameter_m**2

    @property
    def second_moment_m4(self) -> float:
        """I [m^4] about any diameter."""
        return math.pi / 64.0 * (self.outer_diameter_m**4 - self.inner_diameter_m**4)

    @property
    def shear_modulus_pa(self) -> float:
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))


@documented
@dataclass(frozen=True)
class MassParams:
    """Lumped (translational) masses on the tube, each at a node that exists at every mesh size. Tube: 0.118 g."""

    sensor_kg: float = param(1.73809e-05, "kg", "Mass at each sensor point s1, s2 (sensor vane).")
    actuator_kg: float = param(
        3.96473e-07, "kg", "Mass at each actuator point act1, act2 (the part of the Lorentz actuator the tube carries)."
    )
    middle_kg: float = param(0.0, "kg", "Mass at the middle of the top (x = 0).")
    def __post_init__(self) -> None:
        _non_negative(self, "sensor_kg", "actuator_kg", "middle_kg")


@documented
@dataclass(frozen=True)
class ClampParams:
    """Springs from each clamp node (bottom of a stub, zeta = 0 and 1) to the casing, one per global DOF.

    ``inf`` = rigidly clamped. They stand for the compliance of the fixation and act on the displacement
    relative to the casing, so a rigid casing motion does not load them (K12 = 0, Eq. 1). Out-of-plane
    DOFs: ``translation_y_n_m``, ``rotation_x_n_m_rad``, ``rotation_z_n_m_rad``; in-plane:
    ``translation_x_n_m``, ``translation_z_n_m``, ``rotation_y_n_m_rad``.
    """

    translation_x_n_m: float = param(134.877, "N/m", "Clamp spring along x (in-plane).")
    translation_y_n_m: float = param(19.4617, "N/m", "Clamp spring along y (out-of-plane).")
    translation_z_n_m: float = param(52307.8, "N/m", "Clamp spring along z (in-plane).")
    rotation_x_n_m_rad: float = param(0.00150932, "N m/rad", "Clamp spring about x (out-of-plane).")
    rotation_y_n_m_rad: float = param(0.00494449, "N m/rad", "Clamp spring about y (in-plane).")
    rotation_z_n_m_rad: float = param(0.0070639, "N m/rad", "Clamp spring about z (out-of-plane).")
    def __post_init__(self) -> None:
        for name in CLAMP_FIELDS:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and not math.isnan(value)):
                raise ValueError(f"{name} must be positive (inf = rigid), got {value!r}")

    def per_dof(self) -> np.ndarray:
        """Stiffness for the node DOFs [u_x, u_y, u_z, theta_x, theta_y, theta_z]."""
        return np.array([getattr(self, name) for name in CLAMP_FIELDS], dtype=float)


#: ClampParams fields in node-DOF order.
CLAMP_FIELDS = ("translation_x_n_m", "translation_y_n_m", "translation_z_n_m",
                "rotation_x_n_m_rad", "rotation_y_n_m_rad", "rotation_z_n_m_rad")


@documented
@dataclass(frozen=True)
class MeshParams:
    """Mesh density. Doubling both values moves no frequency of the eight by more than 0.17 %."""

    element_length_m: float = param(0.0025, "m", "Largest element length.")
    min_arc_elements: int = param(
        6, "-", "Fewest elements on each 90-degree bend (the chords of a bend converge slowest)."
    )
    def __post_init__(self) -> None:
        _positive(self, "element_length_m")
        if not (isinstance(self.min_arc_elements, int) and self.min_arc_elements >= 1):
            raise ValueError(f"min_arc_elements must be an integer >= 1, got {self.min_arc_elements!r}")


@documented
@dataclass(frozen=True)
class FemParams:
    """The tube-window finite-element model (meter/fem, Section 2, Fig. 2), used when ``[model] name = "fem"``.

    SI units: m, kg, Pa, N/m, N m/rad. Frames: tube plane x-z, z vertical, y out of the plane (the sensor
    direction); x = 0 is the twist axis; z = 0 is the window's bottom. Geometry, masses and clamp are
    calibrated to Table 1's model column by scripts/calibrate_fem.py (it prints the default values; rerun
    it after changing anything here): rms error 0.17 %, largest 0.37 %, the paper's mode order and types.
    The design is a closed rectangular window hanging from two short vertical stubs at the middle of its
    bottom (both tube ends enter the casing there). Its low frequencies come from a compliant fixation:
    the clamp springs are soft, notably in y, so the stub ends move (y at zeta = 0 is ~20 % of the top's
    in modes 1 and 3 and as large in modes 4, 7, 8).
    """

    damping_ratio: float = param(
        0.002, "-",
        "Modal damping ratio zeta of every mode (the FEM itself is undamped, D11 = 0; not published; 0.002 "
        "gives a 0.16 Hz half-power band at 40 Hz).",
    )
    fluid_density_kg_m3: float = param(
        1.2, "kg/m^3",
        'Density rho_f of the fluid in the tube: Table 1 and Fig. 3 are "filled with air". Adds rho_f A_i to '
        "the mass per length and sets the flow velocity U = mdot / (rho_f A_i) of the centrifugal term.",
    )
    origin_m: np.ndarray = param(
        [0.0, -0.026, 0.0], "m",
        "Casing origin O about which the rotations of a0 are imposed (Eq. 3), (x, y, z) in the mesh frame. "
        "y = -0.026: the tube plane lies 26 mm in front of O, the reading of Eq. 26's in-plane rows (for an "
        "in-plane mode F_dis(alpha_Rz) = O_y F_dis(a_x): 0.00018 / -0.00684 and -0.00011 / 0.00425 give "
        "O_y = -0.026 m). z = 0: the window's bottom (the stubs' upper ends); then "
        "F_dis(1,Rx)/F_dis(1,a_y) = -11.2 mm against Eq. 26's -9.96 mm (z = +1.05 mm would match it; "
        "scripts/calibrate_fem.py prints that value).",
    )
    geometry: GeometryParams = table(GeometryParams)
    tube: TubeParams = table(TubeParams)
    masses: MassParams = table(MassParams)
    clamp: ClampParams = table(ClampParams)
    mesh: MeshParams = table(MeshParams)
    def __post_init__(self) -> None:
        if not (isinstance(self.damping_ratio, int | float) and 0.0 <= self.damping_ratio < 1.0):
            raise ValueError(f"damping_ratio must lie in [0, 1), got {self.damping_ratio!r}")
        _positive(self, "fluid_density_kg_m3")
        origin = np.asarray(self.origin_m, dtype=float)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin_m must be 3 finite numbers, got {self.origin_m!r}")
        object.__setattr__(self, "origin_m", origin)
        for name, cls in (("geometry", GeometryParams), ("tube", TubeParams), ("masses", MassParams),
                          ("clamp", ClampParams), ("mesh", MeshParams)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
