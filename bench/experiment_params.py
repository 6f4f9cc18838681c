"""The campaign of Section 4 (``[experiments]``), typed: one run per single direction, one broadband, Table 2.

SI units: m/s^2 and rad/s^2 for casing accelerations, N and N m for force commands, s, Hz, kg/s.
Directions are the platform's Cartesian axes x, y, z, theta_x, theta_y, theta_z; the casing accelerations
a_x ... alpha_Rz at the meter origin follow them. Checks that need other sections (Nyquist, the Welch
segment against the record) stay with the campaign (:func:`bench.runs.setup.lab_setup`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from paramdoc import documented, param, table
from stewart.params import CARTESIAN_AXES
from vibration_control import ControlSpec, DirectionSpec

BROADBAND_PROGRAMS = ("controlled", "open_loop")

TABLE2_EXCITATIONS = ("controlled", "multisine", "random")


def _levels(name: str, values, n: int | None = None) -> tuple[float, ...]:
    """``values`` as a tuple of finite non-negative floats (of length ``n`` if given)."""
    if not isinstance(values, list | tuple) or any(isinstance(v, bool) or not isinstance(v, int | float)
                                                   for v in values):
        raise ValueError(f"{name} must be a list of numbers, got {values!r}")
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) and v >= 0 for v in out):
        raise ValueError(f"{name} must be finite and non-negative, got {values!r}")
    if n is not None and len(out) != n:
        raise ValueError(f"{name} must hold {n} values, got {len(out)}")
    return out


def _bool(name: str, value) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")


@documented
@dataclass(frozen=True)
class BroadbandTranslation(DirectionSpec):
    """Target of a translation of the broadband run: flat over the excited lines, about the level the
    force-space multi-sine of ``force_rms`` gave at the casing (0.5 m/s^2 RMS over 25-640 Hz)."""

    frequencies_hz: tuple = param([25.0, 640.0], "Hz", "Breakpoint frequencies of the target PSD.")
    levels: tuple = param([4.0e-4, 4.0e-4], "(m/s^2)^2/Hz", "One-sided target PSD at the breakpoints.")
    tolerance_db: float = param(3.0, "dB", "Tolerance band of every 1/6-octave band level.")
    abort_db: float = param(6.0, "dB", "Abort band of every 1/6-octave band level (of the current level).")
    rms_limit: float = param(2.0, "m/s^2", "The run stops when the measured RMS exceeds this (4x the target).")


@documented
@dataclass(frozen=True)
class BroadbandRotation(DirectionSpec):
    """Target of a rotation of the broadband run (2.5 rad/s^2 RMS over 25-640 Hz)."""

    frequencies_hz: tuple = param([25.0, 640.0], "Hz", "Breakpoint frequencies of the target PSD.")
    levels: tuple = param([1.0e-2, 1.0e-2], "(rad/s^2)^2/Hz", "One-sided target PSD at the breakpoints.")
    tolerance_db: float = param(3.0, "dB", "Tolerance band of every 1/6-octave band level.")
    abort_db: float = param(6.0, "dB", "Abort band of every 1/6-octave band level (of the current level).")
    rms_limit: float = param(10.0, "rad/s^2", "The run stops when the measured RMS exceeds this (4x the target).")


@documented
@dataclass(frozen=True)
class BroadbandControlSpec(ControlSpec):
    """The broadband run's test specification: casing accelerations at the meter origin per direction."""

    x: DirectionSpec = table(BroadbandTranslation, "a_x [m/s^2].")
    y: DirectionSpec = table(BroadbandTranslation, "a_y [m/s^2].")
    z: DirectionSpec = table(BroadbandTranslation, "a_z [m/s^2].")
    theta_x: DirectionSpec = table(BroadbandRotation, "alpha_Rx [rad/s^2].")
    theta_y: DirectionSpec = table(BroadbandRotation, "alpha_Ry [rad/s^2].")
    theta_z: DirectionSpec = table(BroadbandRotation, "alpha_Rz [rad/s^2].")
    control_band_hz: tuple = param(
        [25.0, 500.0], "Hz", "Band of the reported control error: issue 9's 5-500 Hz within the excited lines.",
    )


SINGLE_DIRECTION_EXCITATIONS = ("open_loop", "controlled")


@documented
@dataclass(frozen=True)
class SingleTranslation(DirectionSpec):
    """Target of a translation in a controlled single-direction run: flat, about the casing level of the
    open-loop run (0.6 N in y gives a_y = 0.068 m/s^2 RMS, 8.5e-6 (m/s^2)^2/Hz over 5-550 Hz)."""

    frequencies_hz: tuple = param([5.0, 550.0], "Hz", "Breakpoint frequencies of the target PSD.")
    levels: tuple = param([8.5e-6, 8.5e-6], "(m/s^2)^2/Hz", "One-sided target PSD at the breakpoints.")
    tolerance_db: float = param(3.0, "dB", "Tolerance band of every 1/6-octave band level.")
    abort_db: float = param(6.0, "dB", "Abort band of every 1/6-octave band level (of the current level).")
    rms_limit: float = param(0.3, "m/s^2", "The run stops when the measured RMS exceeds this (4x the target).")


@documented
@dataclass(frozen=True)
class SingleRotation(DirectionSpec):
    """Target of a rotation in a controlled single-direction run: flat, between the open-loop runs' casing
    levels (0.1 N m gives alpha_Rx = 0.46 and alpha_Rz = 0.24 rad/s^2 RMS): 0.33 rad/s^2 over 5-550 Hz."""

    frequencies_hz: tuple = param([5.0, 550.0], "Hz", "Breakpoint frequencies of the target PSD.")
    levels: tuple = param([2.0e-4, 2.0e-4], "(rad/s^2)^2/Hz", "One-sided target PSD at the breakpoints.")
    tolerance_db: float = param(3.0, "dB", "Tolerance band of every 1/6-octave band level.")
    abort_db: float = param(6.0, "dB", "Abort band of every 1/6-octave band level (of the current level).")
    rms_limit: float = param(1.5, "rad/s^2", "The run stops when the measured RMS exceeds this (4x the target).")


@documented
@dataclass(frozen=True)
class SingleDirectionControlSpec(ControlSpec):
    """The controlled single-direction runs' test specification: each run controls its own direction's
    casing acceleration at the meter origin to this PSD and asks the other five for none."""

    x: DirectionSpec = table(SingleTranslation, "a_x [m/s^2].")
    y: DirectionSpec = table(SingleTranslation, "a_y [m/s^2].")
    z: DirectionSpec = table(SingleTranslation, "a_z [m/s^2].")
    theta_x: DirectionSpec = table(SingleRotation, "alpha_Rx [rad/s^2].")
    theta_y: DirectionSpec = table(SingleRotation, "alpha_Ry [rad/s^2].")
    theta_z: DirectionSpec = table(SingleRotation, "alpha_Rz [rad/s^2].")
    control_band_hz: tuple = param([5.0, 500.0], "Hz", "Band of the reported control error (issue 9: 5-500 Hz).")


@documented
@dataclass(frozen=True)
class SingleDirectionParams:
    """Section 4.2.1: "a random signal in one direction only", the three dominant directions (Fig. 8)."""

    directions: tuple[str, ...] = param(
        ("y", "theta_x", "theta_z"), "", "Directions of the runs, one run each (x, y, z, theta_x, theta_y, theta_z)."
    )
    force_rms: tuple[float, ...] = param(
        (0.6, 0.1, 0.1), "N, N m, N m", "RMS of the band-limited random force/moment command of each run."
    )
    drive_on: bool = param(
        False, "", "The meter's drive is off in the transmissibility runs, so the drive line does not mask mode 3."
    )
    excitation: str = param(
        "open_loop", "",
        '"open_loop" (the paper\'s runs): the band-limited random force of force_rms through the controller\'s '
        'static force->coil transformation; "controlled": the MIMO random controller ([controller.random], '
        "pre-test [controller.pretest]) reaches the casing PSD of `control` in the run's direction and asks "
        "the other five for no motion, from its drive and the leg accelerometers alone; the run is then longer "
        "than duration_s (its measured segment) by the pre-test, the ramp and the corrections.",
    )
    control: ControlSpec = table(
        SingleDirectionControlSpec, "The test specification of the controlled runs (excitation = \"controlled\").",
    )

    def __post_init__(self) -> None:
        if self.excitation not in SINGLE_DIRECTION_EXCITATIONS:
            raise ValueError(f"excitation must be one of {SINGLE_DIRECTION_EXCITATIONS}, got {self.excitation!r}")
        if not isinstance(self.control, ControlSpec):
            raise ValueError(f"control must be a ControlSpec, got {type(self.control).__name__}")
        if not isinstance(self.directions, list | tuple) or not all(d in CARTESIAN_AXES for d in self.directions):
            raise ValueError(f"directions must be among {', '.join(CARTESIAN_AXES)}, got {self.directions!r}")
        object.__setattr__(self, "directions", tuple(self.directions))
        object.__setattr__(self, "force_rms", _levels("force_rms", self.force_rms, len(self.directions)))
        _bool("drive_on", self.drive_on)


@documented
@dataclass(frozen=True)
class BroadbandParams:
    """Section 4.2.2: "a frequency dependent force in all six directions" (Fig. 9, Table 1).

    An orthogonal random-phase periodic multi-sine in force space (Pintelon and Schoukens): the six
    force/moment commands carry lines at every bin k / period_s in [f_min_hz, f_max_hz], at the levels
    ``force_rms`` (no inverse platform model). The run is ``n_realisations`` realisations back to back,
    each ``transient_periods + periods_per_realisation`` periods, with new phases at every realisation
    boundary (groups of six orthogonal realisations). Its length is therefore fixed by this schedule,
    ``n_realisations * (transient_periods + periods_per_realisation) * period_s`` (216 s by default),
    and does not follow ``[experiments] duration_s`` or ``--duration``.
    """

    force_rms: tuple[float, ...] = param(
        (6.0, 6.0, 6.0, 0.8, 0.8, 0.8), "N x3, N m x3",
        "RMS of the force/moment command per Cartesian direction. Above the suspension modes (~22 Hz) the "
        "casing acceleration per force is about flat (the platform's mass line), so these give about "
        "0.5 m/s^2 and 2.5 rad/s^2 at the casing, ten times Table 2's experiment 4: the weakly coupled modes "
        "6 and 7 need it to rise above the optical sensors' noise in y_act.",
    )
    period_s: float = param(
        2.0, "s", "Period T of the multi-sine (line spacing 1 / T); period_s * fs_hz must be an integer."
    )
    f_min_hz: float = param(25.0, "Hz", "Lowest excited line (every bin from here to f_max_hz is excited).")
    f_max_hz: float = param(640.0, "Hz", "Highest excited line.")
    n_realisations: int = param(
        12, "-", "Phase realisations R (two groups of six orthogonal ones; at least 7 for the nonlinear "
        "distortion estimate from the realisation scatter)."
    )
    transient_periods: int = param(
        5, "-", "Periods discarded after every realisation change (the tube's slowest modes ring for "
        "1 / (zeta omega) ~4 s at zeta = 0.001)."
    )
    periods_per_realisation: int = param(
        4, "-", "Periods used per realisation P (the period-to-period scatter gives the noise level)."
    )
    analysis_band_hz: tuple[float, ...] = param(
        (30.0, 620.0), "Hz", "Band of the modal estimator (pLSCF), inside the excited lines."
    )
    seed: int = param(1, "-", "Seed of the realisations' random phases.")
    drive_on: bool = param(False, "", "Whether the meter's drive runs.")
    program: str = param(
        "controlled", "",
        '"controlled": the closed-loop controller ([controller]) reaches the casing targets of `control` '
        "(orthogonal multi-sine in casing space, after a pre-test and a level ramp; the run is then longer "
        'than length_s by the controller\'s pre-test, ramp and corrections); "open_loop": the force-space '
        "multi-sine of `force_rms` through the controller's static output transformation.",
    )
    control: ControlSpec = table(
        BroadbandControlSpec, "The test specification of the controlled run: casing PSD per direction, "
        "tolerance and abort bands, RMS limits (the targets are casing accelerations at the meter origin).",
    )

    def __post_init__(self) -> None:
        if self.program not in BROADBAND_PROGRAMS:
            raise ValueError(f"program must be one of {BROADBAND_PROGRAMS}, got {self.program!r}")
        if not isinstance(self.control, ControlSpec):
            raise ValueError(f"control must be a ControlSpec, got {type(self.control).__name__}")
        object.__setattr__(self, "force_rms", _levels("force_rms", self.force_rms, 6))
        for name in ("period_s", "f_min_hz", "f_max_hz"):
            _levels(name, [getattr(self, name)])
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.f_max_hz <= self.f_min_hz:
            raise ValueError(f"f_max_hz ({self.f_max_hz}) must exceed f_min_hz ({self.f_min_hz})")
        for name, low in (("n_realisations", 6), ("transient_periods", 0), ("periods_per_realisation", 2),
                          ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        band = _levels("analysis_band_hz", self.analysis_band_hz, 2)
        if not (self.f_min_hz <= band[0] < band[1] <= self.f_max_hz):
            raise ValueError(f"analysis_band_hz {band} must be an increasing pair within "
                             f"[f_min_hz, f_max_hz] = [{self.f_min_hz}, {self.f_max_hz}]")
        object.__setattr__(self, "analysis_band_hz", band)
        _bool("drive_on", self.drive_on)

    @property
    def length_s(self) -> float:
        """Length of the broadband run [s]: R (transient + P) T."""
        return self.n_realisations * (self.transient_periods + self.periods_per_realisation) * self.period_s


@documented
@dataclass(frozen=True)
class Table2Params:
    """Section 4.3: disturbances in all directions at five levels, drive on, Delta-phi measured (Table 2);
    and a noise-floor run (drive on, platform quiet) that measures the Delta-phi floor."""

    excitation: str = param(
        "controlled", "",
        '"controlled" (Section 4.3: "a multi-sine signal ... between 1 and 550 Hz"): a periodic multi-sine '
        "on the line grid below in casing space, the run's own random phases, reached by the closed-loop "
        "shaker controller ([controller], test specification [experiments.table2_control]) from its drive "
        'and the leg accelerometers alone. Open-loop alternatives shaped through the platform MODEL (not '
        'what a lab can do; for comparison): "multisine", the same grid through the inverse platform '
        'response; "random", independent band-limited random forces ([excitation.random]).',
    )
    f_min_hz: float = param(1.0, "Hz", "Lowest line of the multi-sine (Section 4.3: 1 Hz).")
    f_max_hz: float = param(550.0, "Hz", "Highest line of the multi-sine (Section 4.3: 550 Hz).")
    lines_per_bandwidth: float = param(
        3.0, "-",
        "The line grid is designed from the NOMINAL model: at least this many lines in the narrowest "
        "half-power bandwidth 2 zeta_i f_i of its modes within [f_min_hz, f_max_hz] (the Coriolis mode: "
        "2 x 0.002 x 39.7 = 0.16 Hz), so that the multi-sine excites the resonance as the continuous "
        "Eq. 29 integral assumes. Line spacing 1 / period_s.",
    )
    period_s: float = param(
        0.0, "s",
        "Period T of the multi-sine. 0: designed, the smallest whole number of seconds with "
        "lines_per_bandwidth lines per narrowest bandwidth (19 s, 0.053 Hz spacing, for the paper's "
        "model); > 0: this period (coarser grids for quick runs). The measured part of every Table 2 run "
        "is a whole number of periods: the run's length after the drive start-up is rounded UP to whole "
        "periods (at least one), whatever duration_s or --duration says.",
    )
    rms_uncertainty: float = param(
        0.015, "-",
        "Normalised random error (one standard deviation) aimed at for a noise-limited row's RMS Delta-phi "
        "(the noise floor, experiment 1): every Table 2 run and the noise-floor run measure at least "
        "T = 1 / (4 eps^2 B_s), B_s being the statistical bandwidth of the demodulator's low-pass "
        "([meter.lowpass]; estimator/rms_uncertainty.py), rounded up to whole periods; a longer duration_s "
        "or --duration measures longer. 0.015 gives 177 s (10 periods of 19 s) with the default filter: "
        "model_with_floor / measured of a noise-limited row then scatters by ~2 % (both its RMS and the "
        "floor's carry 1.5 %), against the 5 % it is judged by; 57 s gave ~4 %. 0: no minimum (quick runs).",
    )
    a_z_rms_m_s2: tuple[float, ...] = param(
        (0.0078, 0.0091, 0.0174, 0.0527, 0.1684), "m/s^2", "a_z RMS of each experiment: Table 2's second column."
    )
    a_y_rms_m_s2: tuple[float, ...] = param(
        (0.000431, 0.0038597, 0.0121105, 0.038471, 0.1197555), "m/s^2",
        "a_y RMS of each experiment. Fig. 10's per-direction spectra are not published; Table 2 shows that "
        "the model error is not proportional to a_z, so a_y (the direction that dominates Delta-phi) is set "
        "in proportion to Table 2's model column (0.2045 ... 56.81). Its scale is the other unpublished "
        "quantity: experiment 4 has a_y = 0.73 a_z, which puts experiment 1's Eq. 29 at 0.2 of its measured "
        "RMS over the sensors' noise floor ([meter.sensors]), noise-limited as the paper's (with a_y = a_z "
        "it was 0.26 and every normalised column ~1.27x the paper's).",
    )
    a_x_per_a_y: float = param(1.0, "-", "a_x RMS relative to a_y.")
    rotation_per_a_y_per_m: float = param(
        5.0, "1/m", "The rotations' RMS relative to a_y [rad/s^2 per m/s^2]."
    )
    seed_stride: int = param(
        100, "-", "Seed offset: experiment k uses [excitation.random] seed + seed_stride * k + direction index."
    )

    def __post_init__(self) -> None:
        if self.excitation not in TABLE2_EXCITATIONS:
            raise ValueError(f"excitation must be one of {TABLE2_EXCITATIONS}, got {self.excitation!r}")
        for name in ("f_min_hz", "f_max_hz", "lines_per_bandwidth"):
            _levels(name, [getattr(self, name)])
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.f_max_hz <= self.f_min_hz:
            raise ValueError(f"f_max_hz ({self.f_max_hz}) must exceed f_min_hz ({self.f_min_hz})")
        _levels("period_s", [self.period_s])
        _levels("rms_uncertainty", [self.rms_uncertainty])
        if not 0 <= self.rms_uncertainty < 1:
            raise ValueError(f"rms_uncertainty must lie in [0, 1), got {self.rms_uncertainty!r}")
        object.__setattr__(self, "a_z_rms_m_s2", _levels("a_z_rms_m_s2", self.a_z_rms_m_s2))
        object.__setattr__(self, "a_y_rms_m_s2", _levels("a_y_rms_m_s2", self.a_y_rms_m_s2, len(self.a_z_rms_m_s2)))
        for name in ("a_x_per_a_y", "rotation_per_a_y_per_m"):
            _levels(name, [getattr(self, name)])
        if isinstance(self.seed_stride, bool) or not isinstance(self.seed_stride, int) or self.seed_stride < 0:
            raise ValueError(f"seed_stride must be a non-negative integer, got {self.seed_stride!r}")




@documented
@dataclass(frozen=True)
class Table2Translation(DirectionSpec):
    """Shape of a translation's target PSD in a controlled Table 2 run; each experiment scales it to its
    RMS (``[experiments.table2]``); levels are relative."""

    frequencies_hz: tuple = param(
        [1.0, 550.0], "Hz", "Breakpoint frequencies of the PSD shape (Section 4.3: the multi-sine's 1-550 Hz).")
    levels: tuple = param(
        [1.0, 1.0], "-", "Relative PSD at the breakpoints (log-log between them). Flat: the paper gives no "
        "shape for its multi-sine (Fig. 10 shows the platform's response, not a target), and the unpublished "
        "a_y scale of [experiments.table2] was set with a flat casing spectrum.")
    tolerance_db: float = param(3.0, "dB", "Tolerance band of every 1/6-octave band level.")
    abort_db: float = param(6.0, "dB", "Abort band of every 1/6-octave band level (of the current level).")
    rms_limit: float = param(
        1.0, "m/s^2", "The run stops when the measured RMS exceeds this (6x experiment 5's a_z; the pre-test's "
        "own level must stay below it).",
    )


@documented
@dataclass(frozen=True)
class Table2Rotation(Table2Translation):
    """Shape of a rotation's target PSD in a controlled Table 2 run (levels relative)."""

    rms_limit: float = param(5.0, "rad/s^2", "The run stops when the measured RMS exceeds this.")


@documented
@dataclass(frozen=True)
class Table2ControlSpec(ControlSpec):
    """Shape of the controlled Table 2 runs' test specification (casing accelerations at the meter origin)."""

    x: DirectionSpec = table(Table2Translation, "a_x.")
    y: DirectionSpec = table(Table2Translation, "a_y.")
    z: DirectionSpec = table(Table2Translation, "a_z.")
    theta_x: DirectionSpec = table(Table2Rotation, "alpha_Rx.")
    theta_y: DirectionSpec = table(Table2Rotation, "alpha_Ry.")
    theta_z: DirectionSpec = table(Table2Rotation, "alpha_Rz.")
    control_band_hz: tuple = param([5.0, 500.0], "Hz", "Band of the reported control error (issue 9: 5-500 Hz).")


@documented
@dataclass(frozen=True)
class Table2ControlParams:
    """The test specification of the controlled Table 2 runs (``[experiments.table2] excitation =
    "controlled"``): each experiment's target PSDs are the ``spec`` shapes scaled to its casing RMS targets
    of ``[experiments.table2]`` over the line grid designed there (the RMS limits are absolute, the same
    for every experiment). The measured part is the run's length rounded up to whole periods."""

    spec: ControlSpec = table(Table2ControlSpec, "PSD shapes, tolerance and abort bands, RMS limit factors.")

    def __post_init__(self) -> None:
        if not isinstance(self.spec, ControlSpec):
            raise ValueError(f"spec must be a ControlSpec, got {type(self.spec).__name__}")


@documented
@dataclass(frozen=True)
class ExperimentsParams:
    """The campaign of Section 4 (``bench reproduce``): three single-direction runs (Fig. 8), one broadband
    3-D run (Fig. 9, Table 1) and the five disturbance levels of Table 2.

    SI units: m/s^2 and rad/s^2 for casing accelerations, N and N m for force commands, s, Hz, kg/s.
    Directions are the platform's Cartesian axes x, y, z, theta_x, theta_y, theta_z; the casing
    accelerations a_x ... alpha_Rz at the meter origin follow them.
    """

    fs_hz: float = param(24000.0, "Hz", "Sample rate of the whole chain (Section 4.1: NI 4472 at 24 kHz).")
    duration_s: float = param(
        60.0, "s", "Length of each run (Section 4.1: 60 s datasets); `bench reproduce --duration` overrides it."
    )
    block_size: int = param(
        24000, "-",
        "Samples per block through the chain (1 s: the node processes' cost is per block); results do not depend "
        "on it (a test). The controller's feedback loop (controller/drive, platform/accelerometers) cuts a "
        "block short where a closed-loop program must observe before it computes its next drive.",
    )
    discard_s: float = param(
        3.0, "s",
        "Start-up transient left out of every analysis (platform from rest, tube modes ring for "
        "~1/(zeta omega) = 2 s at 40 Hz; the drive and the demodulator filter settle).",
    )
    flow_kg_s: float = param(0.0, "kg/s", "Steady mass flow through the tube during the runs (the paper's experiments: no flow).")
    single_direction: SingleDirectionParams = table(SingleDirectionParams)
    broadband: BroadbandParams = table(BroadbandParams)
    table2: Table2Params = table(Table2Params)
    table2_control: Table2ControlParams = table(Table2ControlParams)

    def __post_init__(self) -> None:
        for name in ("fs_hz", "duration_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if isinstance(self.block_size, bool) or not isinstance(self.block_size, int) or self.block_size < 1:
            raise ValueError(f"block_size must be a positive integer, got {self.block_size!r}")
        if not (math.isfinite(self.discard_s) and self.discard_s >= 0):
            raise ValueError(f"discard_s must be >= 0, got {self.discard_s!r}")
        if not math.isfinite(self.flow_kg_s):
            raise ValueError(f"flow_kg_s must be finite, got {self.flow_kg_s!r}")
