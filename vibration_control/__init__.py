"""A MIMO shaker controller that sees only its own drive and its accelerometers (issue 9, Section 2).

Pure numerics, no I/O: a pre-test identifies the 6x6 drive-to-casing FRF, then a multi-sine drive is
corrected line by line until the casing accelerations at the meter origin (reconstructed from the leg
accelerometers with a given static matrix, Eq. 30) reach a test specification. It never uses a model of
the platform. Modules: :mod:`~vibration_control.spec` (specifications, line grids),
:mod:`~vibration_control.pretest`, :mod:`~vibration_control.program` (what a run must reach),
:mod:`~vibration_control.controller` (the closed loop), :mod:`~vibration_control.bands`.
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
from vibration_control.spec import DIRECTIONS, ControlSpec, DirectionSpec, LineGrid

__all__ = [
    "DIRECTIONS",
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
    "Schedule",
    "broadband_program",
    "table2_program",
]
