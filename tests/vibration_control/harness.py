"""Closed-loop test harness: the virtual Stewart platform and its DAQ as the controller's plant.

Only the tests use ``stewart``; the controller sees the drive it produced and the leg accelerometers.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from stewart.accelerometers import AccelerometerArray, CasingReconstructor
from stewart.backends import make_platform
from stewart.geometry import jacobian
from stewart.params import LegParams, PlatformParams
from vibration_control import ControlSpec, DirectionSpec


#: The abort message's form, the same in both modes.
ABORT = re.compile(r"controller: abort: (x|y|z|theta_x|theta_y|theta_z), 1/6-octave band "
                   r"[\d.]+-[\d.]+ Hz at [+-]\d+\.\d dB, beyond the \+-6\.0 dB abort limit")

#: (suspension frequency factor, mass factor): nominal and +-25 %, never tuned on
PLATFORMS = [(1.0, 1.0), (0.75, 1.25), (1.25, 0.75), (1.25, 1.25), (0.75, 0.75)]


def assert_on_target(acc) -> None:
    """Issue 9's control accuracy: every direction within 1 dB RMS and every 1/6-octave band within +-3 dB."""
    assert acc is not None
    for i, d in enumerate(acc.directions):
        assert acc.rms_error_db[i] <= 1.0, (d, acc.as_dict())
        assert abs(acc.worst_band_db[i]) <= 3.0, (d, acc.as_dict())
    assert acc.within_tolerance


def scaled_platform(frequency: float = 1.0, mass: float = 1.0, seed: int = 4472) -> PlatformParams:
    """Default platform with its suspension frequencies scaled by ``frequency`` and its moving mass (and
    inertia) by ``mass``: leg stiffness scaled by ``frequency^2 * mass``."""
    p = PlatformParams()
    stiffness = frequency**2 * mass
    legs = dataclasses.replace(p.legs, stiffness_n_m=list(np.asarray(p.legs.stiffness_n_m) * stiffness))
    assert isinstance(legs, LegParams)
    acc = dataclasses.replace(p.accelerometer, seed=seed)
    return dataclasses.replace(p, legs=legs, accelerometer=acc, mass_kg=p.mass_kg * mass,
                               inertia_kg_m2=(np.asarray(p.inertia_kg_m2) * mass).tolist())


class Plant:
    """Coil currents (6, n) [A] -> DAQ leg accelerometer readings (6, n) [m/s^2], with the DAQ's noise.

    ``coil_scale`` multiplies each coil's current from sample ``fault_sample`` on (a failing amplifier).
    """

    def __init__(self, params: PlatformParams, fs_hz: float, coil_scale=None, fault_sample: int | None = None):
        self.params = params
        self._platform = make_platform(params, fs_hz)
        self._daq = AccelerometerArray(params.accelerometer, fs_hz)
        self._to_force = params.coil.gain_n_per_a * jacobian(params.legs).T  # F_cmd whose currents are i
        self._scale = np.ones(6) if coil_scale is None else np.asarray(coil_scale, dtype=float)
        self._fault = fault_sample
        self.n = 0
        self.casing_matrix = CasingReconstructor(params).matrix

    def process(self, current: np.ndarray) -> np.ndarray:
        i = np.array(current, dtype=float)
        if self._fault is not None:
            idx = self.n + np.arange(i.shape[1])
            i[:, idx >= self._fault] *= self._scale[:, None]
        self.n += i.shape[1]
        block = self._platform.process(self._to_force @ i)
        return self._daq.process(block.leg_acceleration).acceleration


def run_closed_loop(ctl, plant: Plant, block: int, record_drive: bool = False):
    """Run ``ctl`` against ``plant`` with observe blocks of at most ``block`` samples; the drive if asked."""
    pending = np.zeros((6, 0))
    drive = []
    while True:
        d = ctl.drive_ready()
        if record_drive and d.shape[1]:
            drive.append(d)
        pending = np.concatenate([pending, d], axis=1) if pending.shape[1] else d
        if pending.shape[1] == 0:
            break
        take, pending = pending[:, :block], pending[:, block:]
        ctl.observe(plant.process(take))
    return np.concatenate(drive, axis=1) if record_drive else None


def run_ahead(ctl, plant: Plant, block: int, ahead: int) -> tuple[np.ndarray, int]:
    """Run ``ctl`` against ``plant`` as the controller node does, releasing with ``drive_ready(ahead)`` and
    observing in blocks of at most ``block`` samples; the drive. On every release it checks the release
    contract: never past :attr:`drive_known_until`, always the lead past the observed samples, up to
    ``ahead`` past them unless the program waits for an unlock that lies ahead of the observed samples and
    at least the lead before the drive it unlocks (so the platform can compute while the controller
    computes). Returns the drive and the longest release [samples]."""
    lead = ctl._lead
    pending = np.zeros((6, 0))
    drive = []
    released = observed = 0
    while True:
        d = ctl.drive_ready(ahead)
        released += d.shape[1]
        drive.append(d)
        assert released <= ctl.drive_known_until <= ctl.n_total
        assert released >= min(ctl.n_total, observed + lead)
        if released < min(ctl.n_total, observed + max(lead, ahead)):
            unlock = ctl.next_unlock
            assert unlock is not None and observed < unlock <= ctl.drive_known_until - lead
        pending = np.concatenate([pending, d], axis=1) if pending.shape[1] else d
        if pending.shape[1] == 0:
            break
        take, pending = pending[:, :block], pending[:, block:]
        ctl.observe(plant.process(take))
        observed += take.shape[1]
    assert ctl.next_unlock is None and released == ctl.n_total
    return np.concatenate(drive, axis=1), max(d.shape[1] for d in drive)


def assert_drive_independent_of_the_release(make_controller, fs_hz: float, iterations: int,
                                            platform: tuple[float, float] = (1.0, 1.0)) -> None:
    """The drive a controller (``make_controller(plant)``) plays into the same plant (``platform``: the
    suspension frequency and mass factors of :func:`scaled_platform`) is bit-identical
    whether it releases only its lead ahead of the observed samples or up to 2 s or 7 s ahead where the
    drive is already determined (:func:`run_ahead`, blocks of 1 s and 0.3 s), after ``iterations``
    corrections in each; and it did release further ahead than its lead."""
    plant = Plant(scaled_platform(*platform, seed=3), fs_hz)
    ctl = make_controller(plant)
    reference = run_closed_loop(ctl, plant, 240, record_drive=True)
    assert ctl.iterations == iterations
    for ahead_s, block_s in ((2.0, 1.0), (7.0, 0.3)):
        plant = Plant(scaled_platform(*platform, seed=3), fs_hz)
        ctl = make_controller(plant)
        drive, longest = run_ahead(ctl, plant, int(block_s * fs_hz), int(ahead_s * fs_hz))
        assert ctl.iterations == iterations
        assert longest == int(ahead_s * fs_hz) > ctl._lead
        np.testing.assert_array_equal(drive, reference)


def shaker_spec(scale_db: float = 0.0, **direction) -> ControlSpec:
    """A six-direction spec shaped like a shaker test: rising to a plateau, rolling off at the top."""
    g = 10.0 ** (scale_db / 10.0)
    trans = DirectionSpec(frequencies_hz=[1.0, 20.0, 200.0, 550.0], levels=[2e-7 * g, 4e-6 * g, 4e-6 * g, 1e-6 * g],
                          **direction)
    rot = DirectionSpec(frequencies_hz=[1.0, 20.0, 200.0, 550.0], levels=[2e-5 * g, 4e-4 * g, 4e-4 * g, 1e-4 * g],
                        **direction)
    return ControlSpec(x=trans, y=trans, z=trans, theta_x=rot, theta_y=rot, theta_z=rot)


def assert_drive_independent_of_block_size(make_controller, fs_hz: float, iterations: int) -> None:
    """The drive a controller (``make_controller(plant)``, a fresh one each time) plays into the same plant is
    bit-identical when the accelerometer samples come in blocks of 240, 1000 or 24 000 samples (its lead
    must cover 24 000 samples), after ``iterations`` corrections in each."""
    drives = []
    for block in (240, 1000, 24000):
        plant = Plant(scaled_platform(seed=3), fs_hz)
        ctl = make_controller(plant)
        drives.append(run_closed_loop(ctl, plant, block, record_drive=True))
        assert ctl.iterations == iterations
    for d in drives[1:]:
        np.testing.assert_array_equal(d, drives[0])
