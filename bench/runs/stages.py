"""The three stages of the bench's signal path, as block processors: platform, meter, estimator.

Each stage binds library objects into one ``process`` step. The same objects run in one process (the
campaign loops over blocks) or inside a Zenoh node (a loop over messages); nothing here depends on the
block size, so both give the same numbers.

* :class:`PlatformStage`: coil current commands -> Stewart platform -> six leg accelerometers (the DAQ's
  view) and the casing motion a0 at the meter origin (the physics the meter feels).
* :class:`DriveOnMeter`, :class:`DriveOffMeter` (a :class:`MeterStep`): a0 -> the as-built meter (tube,
  drive loop, sensors, phase demodulator) and the casing's accelerometers, by output stream.
* :class:`EstimatorStage`: leg accelerometers + meter sensors + Delta-phi -> Welch cross-spectra of the
  measured casing accelerations (Eq. 30) and [y_act, y_cor], and the RMS of Delta-phi, from the
  ``discard`` sample on; in the broadband run also the leakage-free periodic FRF from the casing
  accelerations to [y_act, y_cor, s1, s2] (:mod:`estimator.periodic_frf`, from sample 0: the estimator
  skips each realisation's transient periods itself); in a Table 2 multi-sine run also the casing
  accelerations' line amplitudes over whole periods from the ``discard`` sample on
  (:mod:`estimator.line_spectrum`: the line form of Eq. 29).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from estimator.line_spectrum import LineSpectrum, LineSpectrumEstimator
from estimator.periodic_frf import PeriodicFrf, PeriodicFrfEstimator
from estimator.phase_statistics import BatchedVariance, StreamingMoments, line_amplitude
from estimator.welch import CrossSpectrum, WelchEstimator, WelchParams
from meter.as_built import SensorNoise
from meter.instrument import MeterInstrument
from meter.simulation import ModalSimulator
from meter.modal import CASING_AXES
from stewart.accelerometers import AccelerometerArray, CasingReconstructor
from stewart.params import PlatformParams

#: Channels of the estimator's cross-spectral matrix: measured casing accelerations, then the meter's
#: actuation and Coriolis displacements (Eq. 15-16).
ESTIMATOR_CHANNELS: tuple[str, ...] = (*CASING_AXES, "y_act", "y_cor")


class ForceSource(Protocol):
    def next(self, n: int) -> np.ndarray: ...


@dataclass(frozen=True)
class PlatformOutput:
    """One block out of the platform stage (samples ``first_sample`` ... ``first_sample + n - 1``).

    Attributes
    ----------
    casing_acceleration : (6, n) array
        a0 at the meter origin, physical [m/s^2, rad/s^2].
    leg_acceleration_measured : (6, n) array
        The six leg accelerometers as the DAQ reads them, in acceleration units [m/s^2].
    """

    first_sample: int
    casing_acceleration: np.ndarray
    leg_acceleration_measured: np.ndarray


class PlatformStage:
    """The hardware: coil current commands (and optionally floor vibration) through the platform to its
    sensors. It generates nothing itself: the drive comes from the controller (``controller/drive``)."""

    def __init__(self, platform_sim, accelerometers: AccelerometerArray, floor: ForceSource | None = None) -> None:
        self.platform = platform_sim
        self.accelerometers = accelerometers
        self.floor = floor
        self.first_sample = 0

    def process(self, current_cmd: np.ndarray) -> PlatformOutput:
        """Advance by one block of coil current commands (6, n) [A]."""
        n = np.shape(current_cmd)[1]
        floor = None if self.floor is None else self.floor.next(n)
        # Only what the node publishes: the platform's other outputs are not computed.
        y = self.platform.process_currents_selected(current_cmd, floor, ("casing", "legs"))
        measured = self.accelerometers.process(y["legs"])
        out = PlatformOutput(self.first_sample, y["casing"], measured.acceleration)
        self.first_sample += n
        return out


class MeterStep(Protocol):
    """The meter's step: one block of casing accelerations a0 (6, n) [m/s^2, rad/s^2] in, the arrays of
    its output streams out, by stream name (:data:`bench.nodes.graph.GRAPH`)."""

    def process(self, casing_acceleration: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
        """Outputs by stream name, and the input-sample index of each Delta-phi output (None: no drive)."""
        ...


class DriveOffMeter:
    """The meter with its drive off: tube response to the casing plus sensor noise (no Delta-phi), and
    the casing's own accelerometers."""

    def __init__(self, tube: ModalSimulator, noise: SensorNoise, casing_accelerometers) -> None:
        self._tube = tube
        self._noise = noise
        self._casing = casing_accelerometers

    def process(self, casing_acceleration: np.ndarray) -> tuple[dict[str, np.ndarray], None]:
        a0 = casing_acceleration
        u = np.zeros((7, a0.shape[1]))
        u[1:] = a0
        return {"sensors": self._noise.process(self._tube.process(u)),
                "casing_accelerometers": self._casing.process(a0)}, None


class DriveOnMeter:
    """The as-built meter with its drive loop and phase demodulator, and the casing's accelerometers."""

    def __init__(self, instrument: MeterInstrument, casing_accelerometers) -> None:
        self.instrument = instrument
        self._casing = casing_accelerometers

    def process(self, casing_acceleration: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        m = self.instrument.process(casing_acceleration)
        return {"sensors": np.vstack([m.s1, m.s2]),
                "casing_accelerometers": self._casing.process(casing_acceleration),
                "drive": np.vstack([m.drive_moment, m.drive_frequency_hz]),
                "phase": np.vstack([m.delta_phi, m.flow])}, m.output_index


@dataclass(frozen=True)
class EstimatorResult:
    """What the estimator stage measured over one run.

    Attributes
    ----------
    spectrum : CrossSpectrum
        Welch cross-spectral matrix of :data:`ESTIMATOR_CHANNELS`.
    delta_phi_mean_rad, delta_phi_rms_rad : float
        Mean and RMS deviation (standard deviation) of Delta-phi over the analysed samples [rad].
    n_delta_phi : int
        Number of Delta-phi samples analysed.
    drive_frequency_hz, drive_amplitude_m : float
        Mean drive (PLL) frequency [Hz] over the analysed samples, and the actuation amplitude |y_act| [m]
        from the measured y_act PSD around it (NaN when the drive is off).
    frf : PeriodicFrf or None
        The broadband run's periodic FRF (casing accelerations -> y_act, y_cor, s1, s2); None in the
        other runs.
    lines : LineSpectrum or None
        A Table 2 multi-sine run's measured casing-acceleration line amplitudes (whole periods after the
        discard, :data:`~meter.modal.CASING_AXES` order); None in the other runs.
    delta_phi_rms_u : float
        Normalised random error of ``delta_phi_rms_rad`` from the scatter of its batches
        (:class:`~estimator.phase_statistics.BatchedVariance`) [-]; NaN when the run has no batches
        (only Table 2's and the noise floor's whole periods are batched) or fewer than two.
    """

    spectrum: CrossSpectrum
    delta_phi_mean_rad: float
    delta_phi_rms_rad: float
    n_delta_phi: int
    drive_frequency_hz: float
    drive_amplitude_m: float
    frf: PeriodicFrf | None = None
    lines: LineSpectrum | None = None
    delta_phi_rms_u: float = float("nan")


class EstimatorStage:
    """Welch cross-spectra and Delta-phi statistics from the ``discard_samples``-th sample on, and the
    periodic FRF from sample ``periodic_start`` when ``periodic`` is given (the broadband run; a
    controlled run's measurement segment begins after the controller's pre-test and ramp), the casing
    accelerations' line amplitudes from the ``discard_samples``-th sample on when ``lines`` is given
    (Table 2's multi-sine), and the Delta-phi RMS's random error over batches of ``batch_samples`` from the
    ``discard_samples``-th sample on when that is given (Table 2's periods)."""

    def __init__(self, platform: PlatformParams, welch: WelchParams, fs_hz: float, discard_samples: int,
                 periodic: PeriodicFrfEstimator | None = None, periodic_start: int = 0,
                 lines: LineSpectrumEstimator | None = None, batch_samples: int | None = None) -> None:
        self.periodic = periodic
        self.periodic_start = int(periodic_start)
        self.lines = lines
        self.reconstruct = CasingReconstructor(platform)
        self.welch = WelchEstimator(welch, fs_hz, ESTIMATOR_CHANNELS)
        self.discard = int(discard_samples)
        self.delta_phi = StreamingMoments()
        self.batches = None if batch_samples is None else BatchedVariance(batch_samples, self.discard)
        self._f_sum = 0.0
        self._n_drive = 0

    def process(self, first_sample: int, leg_acceleration: np.ndarray, s1: np.ndarray, s2: np.ndarray,
                delta_phi_index: np.ndarray | None = None, delta_phi: np.ndarray | None = None,
                drive_frequency_hz: np.ndarray | None = None) -> None:
        """Take one block of samples ``first_sample`` ... (all arrays aligned on it)."""
        n = leg_acceleration.shape[1]
        start = max(0, self.discard - first_sample)
        p0 = max(0, self.periodic_start - first_sample)
        if self.periodic is not None and p0 < n:
            a_all = self.reconstruct.process(leg_acceleration[:, p0:])
            s1p, s2p = s1[p0:], s2[p0:]
            self.periodic.process(a_all, np.vstack([0.5 * (s1p - s2p), 0.5 * (s1p + s2p), s1p, s2p]))
        if start < n:
            a0 = self.reconstruct.process(leg_acceleration[:, start:])
            y_act = 0.5 * (s1[start:] - s2[start:])
            y_cor = 0.5 * (s1[start:] + s2[start:])
            self.welch.process(np.vstack([a0, y_act[None], y_cor[None]]))
            if self.lines is not None:
                self.lines.process(a0)
            if drive_frequency_hz is not None:
                self._f_sum += float(np.sum(drive_frequency_hz[start:]))
                self._n_drive += n - start
        if delta_phi is not None:
            keep = delta_phi_index >= self.discard
            self.delta_phi.update(delta_phi[keep])
            if self.batches is not None:
                self.batches.update(delta_phi_index[keep], delta_phi[keep])

    def result(self) -> EstimatorResult:
        nd = self._n_drive
        spectrum = self.welch.result()
        f_drive = self._f_sum / nd if nd else float("nan")
        return EstimatorResult(
            spectrum=spectrum,
            delta_phi_mean_rad=self.delta_phi.mean,
            delta_phi_rms_rad=self.delta_phi.std,
            n_delta_phi=self.delta_phi.n,
            drive_frequency_hz=f_drive,
            drive_amplitude_m=line_amplitude(spectrum, "y_act", f_drive) if nd else float("nan"),
            frf=None if self.periodic is None else self.periodic.result(),
            lines=None if self.lines is None or self.lines.periods_done == 0 else self.lines.result(),
            delta_phi_rms_u=float("nan") if self.batches is None else self.batches.rms_relative_uncertainty,
        )

