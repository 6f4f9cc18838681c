"""A MIMO shaker controller that sees only its own drive and its accelerometers (issue 9, Section 2).

Pure numerics, no I/O: a pre-test identifies the 6x6 drive-to-casing FRF, then a multi-sine drive is
corrected line by line until the casing accelerations at the meter origin (reconstructed from the leg
accelerometers with a given static matrix, Eq. 30) reach a test specification. It never uses a model of
the platform. Modules: :mod:`~vibration_control.spec` (specifications, line grids),
:mod:`~vibration_control.pretest`, :mod:`~vibration_control.program` (what a run must reach),
:mod:`~vibration_control.controller` (the closed loop), :mod:`~vibration_control.bands`.

Use (e.g. in a controller node between the leg accelerometers and the coils' drive)::

    grid = LineGrid.spanning(fs_hz, 1 / period_s, 1.0, 550.0)
    program = table2_program(spec, grid, measured_periods=3, seed=run_seed)   # or broadband_program(...)
    ctl = Controller(program, ControllerParams(), fs_hz, casing_from_legs)    # R of Eq. 30, 6x6
    while not done:
        send(ctl.drive_ready(ahead))     # (6, m) coil current commands [A], m may be 0
        ctl.observe(legs)                # (6, n) leg accelerometers [m/s^2], any n; raises ControlAbort
    ctl.accuracy().as_dict()             # per direction RMS line error, worst 1/6-octave band, SNR, ...

The random mode (:mod:`~vibration_control.random_target`, :mod:`~vibration_control.randomisation`,
:mod:`~vibration_control.random_control`) reaches a 6x6 spectral density matrix of the casing accelerations
instead, with the same pre-test and the same node interface::

    program = random_program(spec, measured_s=60.0, seed=run_seed,
                             coherences=(Coherence("y", "theta_x", 0.6, 45.0),))   # default uncorrelated
    ctl = RandomController(program, ControllerParams(), fs_hz, casing_from_legs)  # its own: [controller.random]

``ctl.n_total`` is the run's length [samples] and ``ctl.schedule`` where its segments begin (pre-test,
ramp, control, measurement, end; the measurement segment is what an estimator analyses). The drive runs
``ControllerParams.lead_s`` ahead of the accelerometer samples observed, and up to ``ahead`` samples ahead
where it is already determined (``ctl.drive_known_until``; ``ctl.next_unlock`` is how far the controller
must observe before it can compute more); a later run on the same set-up may pass
``pretest=earlier.pretest_result`` and skip its pre-test.
"""

from vibration_control.controller import (
    ControlAbort,
    ControlAccuracy,
    Controller,
    ControllerParams,
    Schedule,
)
from vibration_control.pretest import PretestParams, PretestResult
from vibration_control.program import MultisineProgram, broadband_program, table2_program
from vibration_control.random_control import RandomControlAccuracy, RandomController
from vibration_control.random_params import RandomControllerParams
from vibration_control.random_target import Coherence, RandomProgram, random_program
from vibration_control.spec import DIRECTIONS, ControlSpec, DirectionSpec, LineGrid

__all__ = [
    "DIRECTIONS",
    "Coherence",
    "ControlAbort",
    "ControlAccuracy",
    "ControlSpec",
    "Controller",
    "ControllerParams",
    "DirectionSpec",
    "LineGrid",
    "MultisineProgram",
    "PretestParams",
    "PretestResult",
    "RandomControlAccuracy",
    "RandomController",
    "RandomControllerParams",
    "RandomProgram",
    "Schedule",
    "broadband_program",
    "random_program",
    "table2_program",
]
