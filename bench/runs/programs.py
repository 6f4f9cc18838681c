"""The controller's program of one run: what drive the controller node streams, and when.

A program has the interface of the closed-loop controller (``vibration_control``): ``drive_ready()``
gives every drive sample computable now, ``(6, m)`` coil current commands [A] (``m`` may be 0);
``observe(legs)`` takes the next ``(6, n)`` block of leg accelerometer readings [m/s^2], any ``n``;
``n_total`` is the run's length [samples]; ``schedule`` says where its segments begin [samples];
``accuracy()`` reports what the controller reached (None for an open-loop program).

The runs that are not controlled play an :class:`OpenLoopProgram`: a force generator (the single-direction
random forces of Fig. 8, the broadband run's periodic multi-sine) through the controller's static output
transformation, Cartesian force/moment -> coil currents ``i = R^T F / gain`` from the actuator geometry
and the coils' motor constant (:func:`stewart.linear.force_to_current`). That is a configured
transformation, as a real controller's output stage is given one, not a dynamic model of the platform.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from bench.runs.setup import LabSetup, RunSpec, force_source
from stewart.linear import force_to_current


class ControlAbort(RuntimeError):
    """A controlled run crossed an abort limit; the message names the direction and the band."""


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

    def drive_ready(self) -> np.ndarray: ...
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

    def drive_ready(self) -> np.ndarray:
        m = min(self.n_total, self.observed + self.lead) - self.emitted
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
    forces, crest = force_source(setup, spec)
    return OpenLoopProgram(forces, force_to_current(setup.platform), n_total, lead,
                           None if crest is None else np.asarray(crest))

