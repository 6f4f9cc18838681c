"""The controller's program of one run: what drive the controller node streams, and when.

A program has the interface of the closed-loop controller (``vibration_control``): ``drive_ready(ahead)``
gives the next drive samples, ``(6, m)`` coil current commands [A] (``m`` may be 0): those up to its lead
past the observed accelerometer samples, and up to ``ahead`` past them where the drive is already
determined; ``next_unlock`` is how many accelerometer samples must be observed before more drive is
(None: no more waits);
``observe(legs)`` takes the next ``(6, n)`` block of leg accelerometer readings [m/s^2], any ``n``;
``n_total`` is the run's length [samples]; ``schedule`` says where its segments begin [samples];
``accuracy()`` reports what the controller reached (None for an open-loop program).

The broadband run (``[experiments.broadband] program = "controlled"``) plays a :class:`ClosedLoopProgram`:
the closed-loop controller (:class:`vibration_control.Controller`, ``[controller]``) reaching the casing
targets of its test specification from the leg accelerometers alone; so do the controlled Table 2 runs
and, with ``[experiments.single_direction] excitation = "controlled"``, the single-direction runs, whose
random target SDM the random mode reaches (:class:`vibration_control.RandomController`,
``[controller.random]``). The runs that are not controlled
play an :class:`OpenLoopProgram`: a force generator (the single-direction random forces of Fig. 8, the
Table 2 disturbances, the broadband run's force-space multi-sine when ``program = "open_loop"``) through the controller's static output
transformation, Cartesian force/moment -> coil currents ``i = R^T F / gain`` from the actuator geometry
and the coils' motor constant (:func:`stewart.linear.force_to_current`). That is a configured
transformation, as a real controller's output stage is given one, not a dynamic model of the platform.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from bench.runs.broadband import broadband_plan
from bench.runs.setup import Excitation, LabSetup, RunSpec, force_source, run_setup
from stewart.accelerometers import CasingReconstructor
from stewart.linear import force_to_current
from vibration_control import (
    ControlSpec,
    Controller,
    DirectionSpec,
    LineGrid,
    RandomController,
    broadband_program,
    random_program,
    table2_program,
)
from vibration_control.spec import DIRECTIONS


@dataclass(frozen=True)
class Schedule:
    """Where a run's segments begin [samples]: pre-test, ramp, control, measurement (and its end)."""

    pretest: int = 0
    ramp: int = 0
    control: int = 0
    measurement: int = 0
    end: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"pretest": self.pretest, "ramp": self.ramp, "control": self.control,
                "measurement": self.measurement, "end": self.end}


class Program(Protocol):
    """What the controller node runs (module docstring)."""

    n_total: int

    def drive_ready(self, ahead: int = 0) -> np.ndarray: ...
    @property
    def next_unlock(self) -> int | None: ...
    def observe(self, legs: np.ndarray) -> None: ...
    def accuracy(self) -> Mapping | None: ...


class ForceSource(Protocol):
    def next(self, n: int) -> np.ndarray: ...


class OpenLoopProgram:
    """Play a force generator through the static output transformation, ``lead`` samples ahead.

    Parameters
    ----------
    forces : ForceSource
        ``next(n) -> (6, n)`` Cartesian force/moment commands at P [N, N m].
    transform : (6, 6) array
        Coil currents per unit Cartesian command [A/N, A/(N m)] (:func:`stewart.linear.force_to_current`).
    n_total : int
        Samples of the run [-].
    lead : int
        Drive samples it streams ahead of the last observed accelerometer sample [-] (its output buffer;
        the first ``lead`` are the run's lead frames).
    crest_factor : (6,) array or None
        The force signal's crest factor per direction (multi-sines), reported in the node's reply.
    """

    def __init__(self, forces: ForceSource, transform: np.ndarray, n_total: int, lead: int,
                 crest_factor: np.ndarray | None = None) -> None:
        if lead < 1:
            raise ValueError(f"an open-loop program needs a lead of at least one sample, got {lead}")
        self._forces = forces
        self._transform = np.asarray(transform, dtype=float)
        self.n_total = int(n_total)
        self.lead = int(lead)
        self.crest_factor = crest_factor
        self.schedule = Schedule(end=self.n_total)
        self.emitted = 0
        self.observed = 0

    next_unlock = None
    """Its drive depends on nothing it observes."""

    def drive_ready(self, ahead: int = 0) -> np.ndarray:
        """The next drive samples (6, m) [A]: up to ``max(lead, ahead)`` past the observed ones."""
        m = min(self.n_total, self.observed + max(self.lead, ahead)) - self.emitted
        if m <= 0:
            return np.zeros((6, 0))
        self.emitted += m
        return self._transform @ self._forces.next(m)

    def observe(self, legs: np.ndarray) -> None:
        n = np.shape(legs)[1]
        if self.observed + n > self.emitted:
            raise ValueError(f"observed {self.observed + n} accelerometer samples but only {self.emitted} were "
                             f"driven")
        self.observed += n

    def accuracy(self) -> None:
        """An open-loop program controls nothing."""
        return None


def run_program(setup: LabSetup, spec: RunSpec, n_total: int, lead: int) -> OpenLoopProgram:
    """The program of run ``spec`` of ``n_total`` samples, streaming ``lead`` samples ahead."""
    if controlled(setup, spec):
        ctl = run_controller(setup, spec)
        if ctl.n_total != n_total:
            raise ValueError(f"the run has {n_total} samples but the controller's schedule {ctl.n_total}")
        return ClosedLoopProgram(ctl)
    forces, crest = force_source(setup, spec)
    return OpenLoopProgram(forces, force_to_current(setup.platform), n_total, lead,
                           None if crest is None else np.asarray(crest))


def controlled(setup: LabSetup, spec: RunSpec) -> bool:
    """Whether run ``spec`` is played by the closed-loop controller."""
    if spec.excitation in (Excitation.CONTROLLED, Excitation.CONTROLLED_RANDOM):
        return True
    return spec.excitation is Excitation.PERIODIC and setup.experiments.broadband.program == "controlled"


def run_controller(setup: LabSetup, spec: RunSpec) -> Controller | RandomController:
    """The closed-loop controller of a controlled run (broadband, Table 2 or single direction)."""
    if spec.excitation is Excitation.CONTROLLED:
        return table2_controller(setup, spec)
    if spec.excitation is Excitation.CONTROLLED_RANDOM:
        return single_direction_controller(setup, spec)
    return broadband_controller(setup, spec)


def random_measured_segments(setup: LabSetup) -> int:
    """Welch segments of a controlled random run's measured segment: ``duration_s`` rounded up to whole
    segment hops (at least one segment; ``[controller.random] segment_s``, 50 % overlap)."""
    n_e = int(round(setup.controller.random.segment_s * setup.fs_hz))
    n = int(math.ceil(setup.duration_s * setup.fs_hz - 1e-6))
    return max(1, -(-(n - n_e) // (n_e // 2)) + 1)


def single_direction_controller(setup: LabSetup, spec: RunSpec) -> RandomController:
    """The random controller of a controlled single-direction run: the casing PSD of the run's direction
    (``[experiments.single_direction] control``; the other directions asked for no motion) held over
    ``spec.measured_periods`` Welch segments (or those of the run's length when the spec does not say).

    Configured with the leg accelerometers' geometry (Eq. 30), never with the platform's dynamics.
    """
    (i,) = np.flatnonzero(spec.casing_rms)
    params = setup.controller.random
    k = spec.measured_periods or random_measured_segments(setup)
    n_e = int(round(params.segment_s * setup.fs_hz))
    measured_s = (n_e + (k - 1) * (n_e // 2)) / setup.fs_hz
    program = random_program(setup.experiments.single_direction.control, measured_s, spec.seed,
                             controlled=(DIRECTIONS[i],))
    return RandomController(program, setup.controller, setup.fs_hz, CasingReconstructor(setup.platform).matrix)


def table2_spec(shape: ControlSpec, grid: LineGrid, casing_rms: np.ndarray) -> ControlSpec:
    """The test specification of one Table 2 experiment: each direction's PSD shape scaled so that its
    mean square over ``grid``'s lines is ``casing_rms[d]^2``; bands and RMS limits as in the shape."""
    dirs = []
    for d, rms in zip(shape.directions, np.asarray(casing_rms, dtype=float), strict=True):
        power = float(np.sum(d.psd(grid.f_hz)) * grid.df_hz)
        if power <= 0:
            raise ValueError("the Table 2 PSD shape has no power on the line grid")
        g = rms**2 / power
        dirs.append(DirectionSpec(frequencies_hz=d.frequencies_hz, levels=[g * v for v in d.levels],
                                  tolerance_db=d.tolerance_db, abort_db=d.abort_db, rms_limit=d.rms_limit))
    return ControlSpec(*dirs, control_band_hz=shape.control_band_hz)


def table2_controller(setup: LabSetup, spec: RunSpec) -> Controller:
    """The closed-loop controller of a controlled Table 2 run: one random-phase realisation (the run's
    seed) on Table 2's designed line grid (``setup.table2_grid``, from the nominal model) to its
    experiment's casing targets, held ``spec.measured_periods`` whole periods (or ``setup.table2_periods()``
    when the spec does not say)."""
    tgrid = setup.table2_grid
    if tgrid is None:
        raise ValueError(f"run {spec.name} is controlled but the config has no Table 2 line grid")
    grid = LineGrid(setup.fs_hz, tgrid.period_samples(setup.fs_hz), tgrid.bins())
    periods = spec.measured_periods or setup.table2_periods()
    shape = setup.experiments.table2_control.spec
    program = table2_program(table2_spec(shape, grid, spec.casing_rms), grid, periods, spec.seed)
    return Controller(program, setup.controller, setup.fs_hz, CasingReconstructor(setup.platform).matrix)


def broadband_controller(setup: LabSetup, spec: RunSpec) -> Controller:
    """The closed-loop controller of the broadband run: the orthogonal multi-sine of
    ``[experiments.broadband]`` in casing space, to the targets of its ``control`` spec.

    It is configured with the leg accelerometers' geometry (``casing_from_legs``, Eq. 30: the lab's sensor
    layout), never with the platform's dynamics.
    """
    bb = setup.experiments.broadband
    plan = broadband_plan(bb, setup.fs_hz)
    grid = LineGrid(setup.fs_hz, plan.period_samples, plan.bins)
    program = broadband_program(bb.control, grid, bb.n_realisations, bb.transient_periods,
                                bb.periods_per_realisation, spec.seed)
    return Controller(program, setup.controller, setup.fs_hz, CasingReconstructor(setup.platform).matrix)


class ClosedLoopProgram:
    """A :class:`vibration_control.Controller` or :class:`vibration_control.RandomController` as the
    controller node's program."""

    crest_factor = None

    def __init__(self, controller: Controller | RandomController) -> None:
        self.controller = controller
        self.n_total = controller.n_total
        self.schedule = controller.schedule

    def drive_ready(self, ahead: int = 0) -> np.ndarray:
        return self.controller.drive_ready(ahead)

    @property
    def next_unlock(self) -> int | None:
        return self.controller.next_unlock

    def observe(self, legs: np.ndarray) -> None:
        self.controller.observe(legs)

    def accuracy(self) -> dict | None:
        return self.controller.accuracy_dict()


def run_plan(setup: LabSetup, spec: RunSpec) -> tuple[LabSetup, RunSpec]:
    """The run's setup and spec as every node gets them: its length (the broadband schedule's, or the
    controller's: pre-test, ramp, corrections and the realisations) and, in a controlled run, the first
    sample of the measurement segment the estimator analyses (``spec.analysis_start``)."""
    if not controlled(setup, spec):
        return run_setup(setup, spec), spec
    if spec.excitation is Excitation.CONTROLLED and not spec.measured_periods:
        # Fixed here, from the length asked for, so that every node builds the same schedule from the
        # run's (controller-length) setup.
        spec = replace(spec, measured_periods=setup.table2_periods())
    if spec.excitation is Excitation.CONTROLLED_RANDOM and not spec.measured_periods:
        spec = replace(spec, measured_periods=random_measured_segments(setup))
    ctl = run_controller(setup, spec)
    if spec.drive_on:  # the meter's drive start-up is left out too (it ends long before the measurement)
        setup = replace(setup, discard_samples=setup.drive_on_discard_samples)
    return (replace(setup, duration_s=ctl.n_total / setup.fs_hz),
            replace(spec, analysis_start=int(ctl.schedule.measurement)))

