"""Parameters of the virtual Stewart platform (Section 4.1), one frozen dataclass per component.

Each field carries its default, unit and documentation (:func:`paramdoc.param`); the bench's
``[platform]`` section is generated from them. Every array is converted, checked and made read-only in ``__post_init__``; a bad value raises
``ValueError`` naming the field.

Frames and coordinates (used throughout :mod:`stewart`):

* The world frame is fixed to the floor at rest; its origin is the platform centre P at rest.
* Cartesian platform coordinates x = {x, y, z, theta_x, theta_y, theta_z} (Eq. 30) are the small
  displacement and rotation of the platform frame, whose origin is P.
* Top attachment points are given in the platform frame (relative to P), base attachment points in
  the floor frame (relative to P's rest position).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paramdoc import documented, param, table

#: Names of the six Cartesian platform coordinates (Eq. 30), translations then rotations.
CARTESIAN_AXES: tuple[str, ...] = ("x", "y", "z", "theta_x", "theta_y", "theta_z")

#: Names of the six casing accelerations at the meter origin, the order of ``meter.modal.CASING_AXES``.
CASING_AXES: tuple[str, ...] = ("a_x", "a_y", "a_z", "alpha_Rx", "alpha_Ry", "alpha_Rz")

BACKENDS: tuple[str, ...] = ("linear", "pymunk")

N_LEGS = 6


def frozen_array(name: str, value, shape: tuple[int, ...], *, nonneg: bool = False, positive: bool = False) -> np.ndarray:
    """``value`` as a read-only float array of ``shape``; ValueError naming ``name`` otherwise."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf: {arr}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be positive, got {arr}")
    if nonneg and np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative, got {arr}")
    arr.setflags(write=False)
    return arr


def check_scalar(name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a finite float; ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    if nonneg and v < 0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return v


@documented
@dataclass(frozen=True)
class LegParams:
    """Geometry and suspension of the six legs (a 6-6 Stewart layout with joints on two circles).

    Leg i runs from base joint i, at angle ``base_angles_deg[i]`` on the circle of radius
    ``base_radius_m`` at height ``base_height_m`` (floor frame), to top joint i, at angle
    ``top_angles_deg[i]`` on the circle of radius ``top_radius_m`` at height ``top_height_m`` (platform
    frame). Angles are measured from the +x axis towards +y. Each leg is an axial spring-damper with a
    voice coil in parallel; its elongation q_i is positive when the leg gets longer.

    Default layout: the classic 6-6 layout, joints in pairs on two circles. Base pairs centred at
    90/210/330 deg, top pairs at 30/150/270 deg, each pair +-5 deg: the layout is mirror-symmetric about
    the y-z plane, so (y, z, theta_x) decouple from (x, theta_y, theta_z) exactly. P is the elastic centre
    of this layout (translation and rotation stiffness uncoupled about P). Resulting undamped modes
    (stewart.geometry.suspension_modes): 20.03, 20.13, 20.65, 20.90, 24.13, 24.56 Hz (mixed y/theta_x and
    x/theta_y pairs near 20-21 Hz, z at 24.1 Hz, theta_z at 24.6 Hz). With axial legs on two circles, z and
    theta_z cannot be brought lower relative to the rest: about 1.19 in frequency is the smallest spread
    such a layout allows with a rigid body's inertia.
    """

    base_radius_m: float = param(0.20, "m", "Radius of the base joint circle.")
    top_radius_m: float = param(0.22, "m", "Radius of the top joint circle.")
    base_angles_deg: np.ndarray = param(
        [85.0, 95.0, 205.0, 215.0, 325.0, 335.0], "deg", "Angular positions of the base joints, from +x."
    )
    top_angles_deg: np.ndarray = param(
        [35.0, 145.0, 155.0, 265.0, 275.0, 25.0], "deg", "Angular positions of the top joints, from +x."
    )
    base_height_m: float = param(-0.055, "m", "z of the base joints (floor frame) relative to P.")
    top_height_m: float = param(0.095, "m", "z of the top joints (platform frame) relative to P.")
    stiffness_n_m: np.ndarray = param(
        [111000.0, 111000.0, 111000.0, 111000.0, 111000.0, 111000.0], "N/m",
        "Axial stiffness k_i of each leg (legs 0.233 m long, 49.9 deg from vertical).",
    )
    damping_n_s_m: np.ndarray = param(
        [50.0, 50.0, 50.0, 50.0, 50.0, 50.0], "N s/m",
        "Axial viscous damping c_i of each leg; proportional to stiffness, giving modal damping ratios "
        "zeta = c omega / (2 k) = 0.029-0.035: lightly damped, so the resonances show in a0 (Fig. 10).",
    )
    def __post_init__(self) -> None:
        for name in ("base_radius_m", "top_radius_m"):
            object.__setattr__(self, name, check_scalar(f"legs.{name}", getattr(self, name), positive=True))
        for name in ("base_height_m", "top_height_m"):
            object.__setattr__(self, name, check_scalar(f"legs.{name}", getattr(self, name)))
        for name in ("base_angles_deg", "top_angles_deg"):
            object.__setattr__(self, name, frozen_array(f"legs.{name}", getattr(self, name), (N_LEGS,)))
        object.__setattr__(
            self, "stiffness_n_m", frozen_array("legs.stiffness_n_m", self.stiffness_n_m, (N_LEGS,), positive=True)
        )
        object.__setattr__(
            self, "damping_n_s_m", frozen_array("legs.damping_n_s_m", self.damping_n_s_m, (N_LEGS,), nonneg=True)
        )


@documented
@dataclass(frozen=True)
class CoilParams:
    """The six voice-coil actuators, one in parallel with each leg.

    The force of coil i is ``gain_n_per_a * current_i``; the current follows its command through a
    first-order lag with time constant L/R (``time_constant_s``), or instantly when it is 0 (an ideal
    current amplifier). The command is computed with the same gain, so the gain only sets the current.
    """

    gain_n_per_a: float = param(20.0, "N/A", "Voice-coil motor constant (not published).")
    time_constant_s: float = param(
        0.0, "s",
        "Electrical time constant L/R of the coil current; 0 = ideal current amplifier (no electrical "
        "dynamics). A voltage-driven coil with L = 2 mH, R = 4 Ohm would be 5e-4 s (pole at 318 Hz).",
    )
    def __post_init__(self) -> None:
        object.__setattr__(self, "gain_n_per_a", check_scalar("coil.gain_n_per_a", self.gain_n_per_a, positive=True))
        object.__setattr__(
            self, "time_constant_s", check_scalar("coil.time_constant_s", self.time_constant_s, nonneg=True)
        )


@documented
@dataclass(frozen=True)
class AccelerometerParams:
    """Six single-axis accelerometers colocated with the coils, read by a 24-bit DAQ (NI 4472).

    Endevco 7703A-1000 (a charge accelerometer; the model suffix is its nominal charge sensitivity,
    ~1000 pC/g, not verified here) through a charge amplifier at 1 mV/pC: 1 V/g = 0.10197 V per m/s^2.
    With the NI 4472's +-10 V this gives a +-98 m/s^2 full scale.
    """

    sensitivity_v_per_m_s2: float = param(
        0.10197, "V/(m/s^2)", "Sensitivity of accelerometer plus charge amplifier at the DAQ input."
    )
    noise_asd_m_s2_rthz: float = param(
        3.0e-6, "m/s^2/sqrt(Hz)",
        "Input-referred white noise, one-sided amplitude spectral density (3e-6 ~ 0.3 ug/sqrt(Hz); not published).",
    )
    range_v: float = param(10.0, "V", "DAQ input range +-range_v (NI 4472: +-10 V); readings are clipped there.")
    bits: int = param(
        24, "bit",
        "ADC resolution (NI 4472: 24 bit); the quantisation step is 2 range_v / 2^bits (1.19 uV = 1.17e-5 m/s^2).",
    )
    seed: int = param(4472, "-", "Seed of the noise generator.")
    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "sensitivity_v_per_m_s2",
            check_scalar("accelerometer.sensitivity_v_per_m_s2", self.sensitivity_v_per_m_s2, positive=True),
        )
        object.__setattr__(
            self,
            "noise_asd_m_s2_rthz",
            check_scalar("accelerometer.noise_asd_m_s2_rthz", self.noise_asd_m_s2_rthz, nonneg=True),
        )
        object.__setattr__(self, "range_v", check_scalar("accelerometer.range_v", self.range_v, positive=True))
        if isinstance(self.bits, bool) or not isinstance(self.bits, int) or not 2 <= self.bits <= 32:
            raise ValueError(f"accelerometer.bits must be an integer in 2..32, got {self.bits!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"accelerometer.seed must be a non-negative integer, got {self.seed!r}")


@documented
@dataclass(frozen=True)
class PlatformParams:
    """The virtual 6-DOF Stewart shaker platform of Section 4.1 (Fig. 7): rigid body, legs, coils, sensors.

    SI units: m, kg, s, N, rad; angles of the layout in degrees; frequencies in Hz. Frames: Cartesian
    x = {x, y, z, theta_x, theta_y, theta_z} (Eq. 30) of the platform centre P; top joints in the platform
    frame, base joints in the floor frame, both relative to P (at rest).
    """

    backend: str = param(
        "linear", "",
        '"linear": 6-DOF small-motion model, exact ZOH (stewart.linear.LinearPlatform); "pymunk": nonlinear '
        "planar (y, z, theta_x) model (stewart.planar.PymunkPlanarPlatform).",
    )
    mass_kg: float = param(
        12.0, "kg",
        "Moving mass: platform plus the meter's casing (not published; a 12 kg plate-and-meter assembly).",
    )
    com_m: np.ndarray = param(
        [0.0, 0.0, 0.005], "m",
        "Centre of mass C relative to P, platform frame: 5 mm above P, so y and theta_x (x and theta_y) "
        'couple into mixed modes, as the paper saw ("the platform is not only rotating, but also '
        'translating in y", Sec. 4.2.1).',
    )
    inertia_kg_m2: np.ndarray = param(
        [[0.30, 0.0, 0.0], [0.0, 0.29, 0.0], [0.0, 0.0, 0.585]], "kg m^2",
        "Inertia tensor about the centre of mass, platform axes; symmetric, positive definite, and its "
        "principal moments obey the triangle inequality (I1 <= I2 + I3), as any rigid body's do. Chosen "
        'with the legs so that all six suspension modes lie near 22 Hz (Sec. 4.1: "about 22 Hz in all '
        'directions"); Ixx != Iyy splits the otherwise degenerate pairs, Izz is just under Ixx + Iyy (a '
        "flat body: the bound of any rigid body).",
    )
    meter_origin_m: np.ndarray = param(
        [0.0, 0.0, 0.05], "m",
        "The meter's casing origin O (Fig. 11a, where a0 is imposed) relative to P, platform frame: above "
        "P, so a rotation about x also moves O in y.",
    )
    legs: LegParams = table(LegParams)
    coil: CoilParams = table(CoilParams)
    accelerometer: AccelerometerParams = table(AccelerometerParams)
    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"platform.backend must be one of {BACKENDS}, got {self.backend!r}")
        object.__setattr__(self, "mass_kg", check_scalar("platform.mass_kg", self.mass_kg, positive=True))
        object.__setattr__(self, "com_m", frozen_array("platform.com_m", self.com_m, (3,)))
        object.__setattr__(self, "meter_origin_m", frozen_array("platform.meter_origin_m", self.meter_origin_m, (3,)))
        inertia = frozen_array("platform.inertia_kg_m2", self.inertia_kg_m2, (3, 3))
        scale = np.abs(inertia).max()
        if scale == 0 or not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * scale):
            raise ValueError(f"platform.inertia_kg_m2 must be symmetric and non-zero, got {inertia.tolist()}")
        principal = np.linalg.eigvalsh(inertia)
        if principal[0] <= 0:
            raise ValueError(f"platform.inertia_kg_m2 must be positive definite, principal moments {principal}")
        if principal[2] > principal[0] + principal[1] * (1 + 1e-12):
            raise ValueError(
                f"platform.inertia_kg_m2 principal moments {principal} violate I3 <= I1 + I2 (no rigid body has them)"
            )
        object.__setattr__(self, "inertia_kg_m2", inertia)
        for name, cls in (("legs", LegParams), ("coil", CoilParams), ("accelerometer", AccelerometerParams)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"platform.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
