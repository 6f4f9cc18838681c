"""The campaign of Section 4: which runs, and how one run goes through the three stages in one process.

Runs (``[experiments]``):

* ``single_<direction>``: band-limited random force in one platform direction, drive off (Fig. 8); or,
  with ``[experiments.single_direction] excitation = "controlled"``, the casing PSD of that direction
  reached by the MIMO random controller;
* ``broadband``: an orthogonal periodic multi-sine in all six force directions, drive off (Fig. 9,
  Table 1); its length is its schedule's (:mod:`bench.runs.broadband`, :func:`run_setup`);
* ``table2_<k>``: disturbances in all six directions at the five levels of Table 2, drive on, Delta-phi
  measured (Table 2): by default a periodic multi-sine on the line grid designed from the nominal model
  (:mod:`bench.runs.table2`), whole periods measured after the drive's start-up;
* ``table2_floor``: the noise-floor run, drive on, platform quiet (zero force): its Delta-phi is the
  meter's own floor, a row of Table 2.

Everything a run needs is built from the config here; its outcome (:class:`RunResult`) holds only what the
estimator measured from the signals.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from bench.config import ConfigError, build
from bench.experiment_params import ExperimentsParams
from bench.runs.broadband import PeriodicForces, broadband_plan
from bench.runs.models import nominal_model
from bench.runs.table2 import LineGrid, design_line_grid, measured_periods, noise_limited_record_s
from bench.runs.stages import DriveOffMeter, DriveOnMeter, EstimatorResult, MeterStep, PlatformStage
from estimator.welch import WelchParams
from meter.as_built import AsBuiltParams, SensorNoise, SensorNoiseParams, as_built_model
from meter.coriolis_modes import sensitivity_harmonic
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams, startup_samples
from meter.instrument import MeterInstrument
from meter.lowpass import LowPassParams
from meter.modal import ModalModel
from meter.simulation import ModalSimulator
from stewart.accelerometers import AccelerometerArray, CasingAccelerometers
from stewart.backends import make_platform
from stewart.drive_shaping import RandomForces, casing_variance_gains, flat_casing_multisine, random_force_levels
from stewart.excitation import ExcitationParams
from stewart.params import CARTESIAN_AXES, PlatformParams
from vibration_control import ControllerParams

class RunKind(enum.StrEnum):
    """What a run is for in the campaign."""

    SINGLE = "single"
    """Random force in one platform direction, drive off (Fig. 8)."""
    BROADBAND = "broadband"
    """All six directions, drive off (Fig. 9, Table 1)."""
    TABLE2 = "table2"
    """A disturbance level of Table 2, drive on (Delta-phi measured)."""
    NOISE_FLOOR = "noise_floor"
    """Drive on, platform quiet: the Delta-phi noise floor (a row of Table 2)."""


class Excitation(enum.StrEnum):
    """The platform's force signal."""

    RANDOM = "random"
    MULTISINE = "multisine"
    PERIODIC = "periodic"
    """The broadband run's orthogonal periodic multi-sine ([experiments.broadband]): in casing space under
    the controller, or in force space open loop."""
    CONTROLLED = "controlled"
    """Table 2's multi-sine on its designed line grid in casing space, reached by the closed-loop
    controller to ``casing_rms`` ([experiments.table2_control] spec, [controller])."""
    CONTROLLED_RANDOM = "controlled_random"
    """A single-direction run's casing PSD ([experiments.single_direction] control), reached by the random
    controller ([controller.random]); ``casing_rms`` is the target's RMS in the run's direction, 0 in the
    others (asked for no motion)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the campaign.

    Attributes
    ----------
    name : str
        ``single_y``, ``broadband``, ``table2_1`` ...
    kind : RunKind
        What the run is for (a string of its value is accepted).
    drive_on : bool
        Whether the meter's drive (and so Delta-phi) runs.
    excitation : Excitation
        The force signal (a string of its value is accepted).
    force_rms : (6,) array or None
        Force RMS per direction [N, N m] (random and periodic runs).
    casing_rms : (6,) array or None
        Intended casing RMS per direction [m/s^2, rad/s^2] (multi-sine runs, and the targets the random
        levels were solved for).
    seed : int
        Seed of the random forces (periodic: of the realisations' phases).
    experiment : int or None
        Table 2's experiment number.
    analysis_start : int
        First sample the estimator analyses [samples]: the start of the controller's measurement segment
        in a controlled run (the test plan, set by :func:`bench.runs.programs.run_plan`); 0 otherwise, and
        then ``[experiments] discard_s`` applies.
    measured_periods : int
        Whole multi-sine periods a controlled Table 2 run records once converged, or the Welch segments of
        a controlled random run's measured segment (set by :func:`bench.runs.programs.run_plan` from the
        run's length, rounded up); 0 before.
    """

    name: str
    kind: RunKind
    drive_on: bool
    excitation: Excitation
    force_rms: np.ndarray | None
    casing_rms: np.ndarray | None
    seed: int
    experiment: int | None = None
    analysis_start: int = 0
    measured_periods: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"spec.name must be a non-empty string, got {self.name!r}")
        for name, cls in (("kind", RunKind), ("excitation", Excitation)):
            try:
                object.__setattr__(self, name, cls(getattr(self, name)))
            except ValueError:
                raise ValueError(f"spec.{name} must be one of {', '.join(m.value for m in cls)}, "
                                 f"got {getattr(self, name)!r}") from None
        for name in ("force_rms", "casing_rms"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"spec.{name} must be null or 6 finite non-negative numbers, got {value!r}")
            object.__setattr__(self, name, arr)
        if self.excitation in (Excitation.RANDOM, Excitation.PERIODIC) and self.force_rms is None:
            raise ValueError(f"spec.force_rms is needed for a {self.excitation.value} excitation")
        if (self.excitation in (Excitation.MULTISINE, Excitation.CONTROLLED, Excitation.CONTROLLED_RANDOM)
                and self.casing_rms is None):
            raise ValueError(f"spec.casing_rms is needed for a {self.excitation.value} excitation")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ValueError(f"spec.seed must be an integer >= 0, got {self.seed!r}")
        a = self.analysis_start
        if isinstance(a, bool) or not isinstance(a, int | np.integer) or a < 0:
            raise ValueError(f"spec.analysis_start must be an integer >= 0, got {a!r}")
        m = self.measured_periods
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 0:
            raise ValueError(f"spec.measured_periods must be an integer >= 0, got {m!r}")


@dataclass
class StageTimes:
    """Wall time spent in each stage during a run [s]."""

    excitation_platform: float = 0.0
    meter: float = 0.0
    estimator: float = 0.0
    controller: float = 0.0


@dataclass(frozen=True)
class RunResult:
    """What one run measured: the estimator's view and a little bookkeeping."""

    spec: RunSpec
    estimate: EstimatorResult
    duration_s: float
    n_samples: int
    crest_factor: np.ndarray | None
    times: StageTimes = field(default_factory=StageTimes)
    control: Mapping[str, Any] | None = None
    """The controller's report of a controlled run: its ``schedule`` [samples] and the ``accuracy`` it
    measured from the accelerometers (:meth:`vibration_control.ControlAccuracy.as_dict`); None open loop."""
    cpu: StageTimes = field(default_factory=StageTimes)
    """CPU time of each stage's thread in it [s] (``times`` is the wall time)."""


@dataclass(frozen=True)
class LabSetup:
    """Everything built once from the config: parameters, nominal and as-built models, S."""

    cfg: Mapping[str, Any]
    experiments: ExperimentsParams
    fs_hz: float
    duration_s: float
    block_size: int
    discard_samples: int
    flow_kg_s: float
    platform: PlatformParams
    excitation: ExcitationParams
    welch: WelchParams
    lowpass: LowPassParams
    drive: DriveParams
    demodulator: DemodulatorParams
    sensors: SensorNoiseParams
    controller: ControllerParams
    nominal: ModalModel
    as_built: ModalModel
    sensitivity_rad_s_per_kg: float
    table2_grid: LineGrid | None = None
    """Table 2's multi-sine lines (None with a random Table 2 excitation)."""
    table2_min_measured_s: float = 0.0
    """Shortest measured part of a Table 2 or noise-floor run [s]: the record that measures a
    noise-limited RMS to ``[experiments.table2] rms_uncertainty`` (:func:`noise_limited_record_s`)."""

    @property
    def drive_on_discard_samples(self) -> int:
        """Samples left out of a drive-on run: the drive's start-up (sweep and ring-down) and its
        settling time, at least ``discard_samples``."""
        return max(self.discard_samples,
                   startup_samples(self.drive, self.fs_hz) + math.ceil(self.drive.settle_time_s * self.fs_hz))

    def table2_periods(self) -> int:
        """Whole periods a Table 2 or noise-floor run measures: its length less the drive's start-up, at
        least ``table2_min_measured_s``, rounded up to whole periods of the line grid."""
        measured_s = max(self.duration_s - self.drive_on_discard_samples / self.fs_hz, self.table2_min_measured_s)
        return measured_periods(measured_s, self.table2_grid.period_s)


def lab_setup(cfg: Mapping[str, Any], duration_s: float | None = None, block_size: int | None = None) -> LabSetup:
    """Build and validate everything a campaign needs from the config tree (``duration_s`` [s] and
    ``block_size`` override ``[experiments]``)."""
    ex = build(ExperimentsParams, cfg["experiments"], "experiments")
    fs = ex.fs_hz
    duration = float(ex.duration_s if duration_s is None else duration_s)
    block = ex.block_size if block_size is None else block_size
    if not (math.isfinite(fs) and fs > 0):
        raise ConfigError(f"experiments.fs_hz must be positive, got {fs}")
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"experiments.duration_s (or --duration) must be positive, got {duration}")
    if isinstance(block, bool) or not isinstance(block, int) or block < 1:
        raise ConfigError(f"experiments.block_size must be a positive integer, got {block}")
    discard = int(round(ex.discard_s * fs))
    if discard < 0 or discard >= duration * fs:
        raise ConfigError(f"experiments.discard_s = {ex.discard_s} must lie in [0, duration {duration} s)")
    try:
        broadband_plan(ex.broadband, fs)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    platform = build(PlatformParams, cfg["platform"], "platform")
    excitation = build(ExcitationParams, cfg["excitation"], "excitation")
    for name, f_hi in (("excitation.multisine.f_max_hz", excitation.multisine.f_max_hz),
                       ("excitation.random.f_high_hz", excitation.random.f_high_hz)):
        if f_hi >= fs / 2:
            raise ConfigError(f"{name} = {f_hi} Hz is not below Nyquist ({fs / 2} Hz)")
    welch = build(WelchParams, cfg["estimator"]["welch"], "estimator.welch")
    if welch.segment_length > duration * fs - discard:
        raise ConfigError(f"a run of {duration} s (less discard_s) is shorter than one Welch segment "
                          f"({welch.segment_length} samples)")
    nominal = nominal_model(cfg)
    hardware_base = nominal_model(cfg, cfg["meter"]["hardware_model"])
    as_built = as_built_model(hardware_base, build(AsBuiltParams, cfg["meter"]["as_built"], "meter.as_built"))
    drive = build(DriveParams, cfg["meter"]["drive"], "meter.drive")
    lowpass = build(LowPassParams, cfg["meter"]["lowpass"], "meter.lowpass")
    grid = None
    if ex.table2.excitation in ("multisine", "controlled"):
        try:
            grid = design_line_grid(ex.table2, nominal)
            grid.period_samples(fs)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        if grid.f_max_hz >= fs / 2:
            raise ConfigError(f"experiments.table2.f_max_hz = {grid.f_max_hz} Hz is not below Nyquist ({fs / 2} Hz)")
    return LabSetup(
        cfg=cfg, experiments=ex, fs_hz=fs, duration_s=duration, block_size=block, discard_samples=discard,
        flow_kg_s=ex.flow_kg_s, platform=platform, excitation=excitation, welch=welch,
        lowpass=lowpass, drive=drive,
        demodulator=build(DemodulatorParams, cfg["meter"]["demodulator"], "meter.demodulator"),
        sensors=build(SensorNoiseParams, cfg["meter"]["sensors"], "meter.sensors"),
        controller=build(ControllerParams, cfg["controller"], "controller"),
        nominal=nominal, as_built=as_built,
        # The instrument's calibration constant S (Eq. 20) is the nominal model's, as a maker would
        # calibrate from the design; the as-built tube's true S differs slightly.
        sensitivity_rad_s_per_kg=sensitivity_harmonic(nominal),
        table2_grid=grid,
        table2_min_measured_s=noise_limited_record_s(ex.table2.rms_uncertainty, lowpass, fs),
    )


def campaign_runs(setup: LabSetup) -> list[RunSpec]:
    """The campaign's runs in order, with their excitation levels solved from the config targets."""
    ex = setup.experiments
    rnd = setup.excitation.random
    runs: list[RunSpec] = []
    single = ex.single_direction
    for k, (direction, level) in enumerate(zip(single.directions, single.force_rms, strict=True)):
        i = CARTESIAN_AXES.index(direction)
        if single.excitation == "controlled":  # the controller finds the drive: no force level
            target = np.zeros(6)
            d = single.control.directions[i]
            f = np.linspace(d.frequencies_hz[0], d.frequencies_hz[-1], 4096)
            target[i] = np.sqrt(np.trapezoid(d.psd(f), f))
            runs.append(RunSpec(f"single_{direction}", RunKind.SINGLE, single.drive_on, Excitation.CONTROLLED_RANDOM,
                                None, target, rnd.seed + 10 * k))
            continue
        force = np.zeros(6)
        force[i] = level
        runs.append(RunSpec(f"single_{direction}", RunKind.SINGLE, single.drive_on, Excitation.RANDOM, force, None,
                            rnd.seed + 10 * k))
    bb = ex.broadband
    runs.append(RunSpec("broadband", RunKind.BROADBAND, bb.drive_on, Excitation.PERIODIC, np.asarray(bb.force_rms),
                        None, bb.seed))
    t2 = ex.table2
    # Controlled: the targets are casing RMS values, the controller finds the drive (no platform model).
    excitation = Excitation(t2.excitation)
    gains = casing_variance_gains(setup.platform, rnd, setup.fs_hz) if excitation is Excitation.RANDOM else None
    for k, (az, ay) in enumerate(zip(t2.a_z_rms_m_s2, t2.a_y_rms_m_s2, strict=True)):
        rot = t2.rotation_per_a_y_per_m * ay
        target = np.array([t2.a_x_per_a_y * ay, ay, az, rot, rot, rot])
        seed = rnd.seed + t2.seed_stride * (k + 1)
        force = random_force_levels(gains, target) if gains is not None else None
        runs.append(RunSpec(f"table2_{k + 1}", RunKind.TABLE2, True, excitation, force, target, seed, k + 1))
    # The noise floor: drive on, zero force (its own seed, so its own noise realisation).
    runs.append(RunSpec("table2_floor", RunKind.NOISE_FLOOR, True, Excitation.RANDOM, np.zeros(6), None,
                        rnd.seed + t2.seed_stride * (len(t2.a_z_rms_m_s2) + 1)))
    return runs


# ----------------------------------------------------------------------------------------- one run
def run_setup(setup: LabSetup, spec: RunSpec) -> LabSetup:
    """``setup`` with the run's own length: the broadband schedule's for a periodic run (R (transient +
    P) T, whatever ``duration_s``), ``setup`` itself otherwise."""
    if spec.excitation is Excitation.PERIODIC:
        plan = broadband_plan(setup.experiments.broadband, setup.fs_hz)
        return replace(setup, duration_s=plan.n_samples / setup.fs_hz)
    if not spec.drive_on:
        return setup
    # Drive on: the start-up is discarded; a Table 2 multi-sine is measured over whole periods.
    discard = setup.drive_on_discard_samples
    if spec.excitation is Excitation.CONTROLLED:
        # The length is the controller's (bench.runs.programs.run_plan); the start-up lies in its pre-test.
        return replace(setup, discard_samples=discard)
    n = int(round(setup.duration_s * setup.fs_hz))
    if spec.kind in (RunKind.TABLE2, RunKind.NOISE_FLOOR) and setup.table2_grid is not None:
        n = discard + setup.table2_grid.period_samples(setup.fs_hz) * setup.table2_periods()
    elif n <= discard:
        raise ConfigError(f"a drive-on run of {setup.duration_s:g} s is not longer than the drive's start-up "
                          f"and settling ({discard / setup.fs_hz:g} s)")
    return replace(setup, duration_s=n / setup.fs_hz, discard_samples=discard)


def force_source(setup: LabSetup, spec: RunSpec):
    """The force generator of a run and the multi-sine's crest factor (None for random)."""
    if spec.excitation in (Excitation.CONTROLLED, Excitation.CONTROLLED_RANDOM):
        raise ValueError(f"run {spec.name} is controlled: its drive comes from the controller, not a force source")
    if spec.excitation is Excitation.PERIODIC:
        ms = PeriodicForces(replace(setup.experiments.broadband, force_rms=tuple(spec.force_rms), seed=spec.seed),
                            setup.fs_hz)
        return ms, ms.crest_factor
    if spec.excitation == "multisine":
        grid = setup.table2_grid
        if grid is None:
            raise ConfigError("a multi-sine Table 2 run needs experiments.table2.excitation = \"multisine\"")
        # Open loop (for comparison with the controlled default): Table 2's periodic multi-sine on its
        # designed grid, the run's own phases, shaped through the inverse platform MODEL.
        lines = replace(setup.excitation.multisine, f_min_hz=grid.f_min_hz, f_max_hz=grid.f_max_hz,
                        line_spacing_hz=grid.spacing_hz, period_s=grid.period_s, phase_kind="random",
                        rephase_every_period=False, seed=int(spec.seed))
        ms = flat_casing_multisine(setup.platform, lines, spec.casing_rms, setup.fs_hz)
        return ms, ms.crest_factor
    return RandomForces(setup.excitation.random, spec.force_rms, setup.fs_hz, spec.seed), None


def make_platform_stage(setup: LabSetup, spec: RunSpec) -> PlatformStage:
    """The platform hardware of a run: it takes the coil currents of the controller's drive stream; its
    accelerometers draw the run's own noise realisation."""
    acc = replace(setup.platform.accelerometer, seed=run_noise_seed(setup.platform.accelerometer.seed, spec.seed))
    return PlatformStage(make_platform(setup.platform, setup.fs_hz), AccelerometerArray(acc, setup.fs_hz))


def run_noise_seed(config_seed: int, run_seed: int) -> int:
    """A noise seed from the config's seed and the run's: every run its own realisation."""
    return int(np.random.SeedSequence([int(config_seed), int(run_seed)]).generate_state(1)[0])


CASING_NOISE_STREAM = 1
"""Third word of the casing-accelerometer noise seed [accelerometer seed, run seed, this]: keeps the
stream apart from the leg accelerometers' generator, which is seeded with the accelerometer seed alone."""


def make_meter(setup: LabSetup, spec: RunSpec) -> MeterStep:
    """The meter's step for a run: drive on (instrument) or off (tube and sensors only)."""
    acc = setup.platform.accelerometer
    casing = CasingAccelerometers(acc.noise_asd_m_s2_rthz, setup.fs_hz, [acc.seed, spec.seed, CASING_NOISE_STREAM])
    if not spec.drive_on:
        return DriveOffMeter(ModalSimulator(setup.as_built, setup.fs_hz, setup.flow_kg_s),
                             SensorNoise(setup.sensors, setup.fs_hz, int(spec.seed)), casing)
    # The electronics are designed from the nominal model (the drive's search range), never the truth.
    return DriveOnMeter(MeterInstrument(setup.as_built, setup.drive, setup.lowpass, setup.demodulator,
                                        setup.sensors, setup.fs_hz, setup.sensitivity_rad_s_per_kg,
                                        setup.flow_kg_s, design_model=setup.nominal,
                                        noise_seed=int(spec.seed)), casing)
