"""The virtual Coriolis meter: tube, sensors, drive loop and phase demodulator as one block processor.

Input: the casing accelerations a0 (Eq. 3) sample by sample. A block is one call of the compiled kernel
:func:`dsp_kernels.instrument.meter_block`, which splits it at the control-period boundaries of the
absolute sample index and runs, per segment (:func:`dsp_kernels.instrument.meter_segment`), sample by
sample:

1. the drive moment s G cos(theta) with G and the frequency fixed at the period start (open loop within
   a period, hence causal);
2. the tube (Eq. 8 with u = [M_act; a0], the exact-ZOH modal recursion of :class:`ModalSimulator`) and
   its sensor outputs;
3. the sensors' noise (:class:`~meter.as_built.SensorNoise`'s stream, drawn as the kernel goes);
4. the drive's phase-detector sums on the measured y_act = (s1 - s2)/2, and at each period's end the
   drive's own step (:class:`~meter.drive.Drive`: the start-up's sweep and record, then the loops); the
   start-up's fit of its record runs in Python, between two calls;
5. the demodulator's mixing and low-pass (:class:`~meter.demodulator.PhaseDemodulator`), whose phases
   follow for the whole block.

The result does not depend on how a0 arrives in blocks (every state is carried sample by sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dsp_kernels.instrument import meter_block
from dsp_kernels.work import WorkArrays
from meter.as_built import SensorNoise, SensorNoiseParams
from meter.demodulator import DemodulatorParams, PhaseDemodulator
from meter.drive import Drive, DriveParams, actuation_resonance
from meter.lowpass import LowPassParams
from meter.modal import ModalModel
from meter.simulation import ModalSimulator

@dataclass(frozen=True)
class InstrumentBlock:
    """The instrument's output for one input block of n samples.

    Attributes
    ----------
    start_sample : int
        Absolute index of the block's first sample.
    s1, s2 : (n,) arrays
        Sensor signals as measured (as-built gains and crosstalk, noise) [m].
    drive_moment : (n,) array
        Drive moment M_act [N m].
    drive_frequency_hz : (n,) array
        Drive (PLL) frequency in force at each sample [Hz].
    reference_phase : (n,) array
        Reference phase theta of the PLL waveforms [rad].
    output_index : (m,) int array
        Absolute sample indices of the (decimated) outputs below.
    delta_phi : (m,) array
        Phase difference Delta phi [rad] (Eq. 24).
    flow : (m,) array
        Measured mass flow Delta phi / S [kg/s] (Eq. 20).
    settled : (m,) bool array
        True where the output lies after the settling time ``settle_time_s``.
    """

    start_sample: int
    s1: np.ndarray
    s2: np.ndarray
    drive_moment: np.ndarray
    drive_frequency_hz: np.ndarray
    reference_phase: np.ndarray
    output_index: np.ndarray
    delta_phi: np.ndarray
    flow: np.ndarray
    settled: np.ndarray

    @property
    def y_act(self) -> np.ndarray:
        """Measured actuation displacement (s1 - s2)/2 [m] (Eq. 15)."""
        return 0.5 * (self.s1 - self.s2)

    @property
    def y_cor(self) -> np.ndarray:
        """Measured Coriolis displacement (s1 + s2)/2 [m] (Eq. 16)."""
        return 0.5 * (self.s1 + self.s2)


@dataclass(frozen=True)
class InstrumentStatus:
    """Instrument state after the last processed sample (drive values from the last control period)."""

    sample_index: int
    drive_frequency_hz: float
    amplitude_m: float
    phase_error_rad: float
    moment_n_m: float
    locked: bool
    settled: bool


class MeterInstrument:
    """The virtual Coriolis mass-flow meter as a block processor.

    Parameters
    ----------
    model_as_built : ModalModel
        The instrument's tube (e.g. :func:`meter.as_built.as_built_model` of the nominal model); its
        sensor rows are the sensors as built.
    drive : DriveParams
    lowpass : LowPassParams
    demodulator : DemodulatorParams
    sensors : SensorNoiseParams
    fs_hz : float
        Sample rate [Hz].
    sensitivity_rad_s_per_kg : float
        S of Eq. 20 used to turn Delta phi into a flow [rad s/kg].
    flow_kg_s : float
        The true mass flow through the tube at start [kg/s].
    initial_frequency_hz : float, optional
        PLL start frequency [Hz] for the model-based start-ups; default: the design model's (sampled)
        actuation resonance at ``flow_kg_s``.
    design_model : ModalModel, optional
        The model the electronics are designed from (the nominal model: it sets the drive's start-up
        search range and sweep moment, :mod:`meter.drive`); default ``model_as_built`` (library tests).
    noise_seed : int, optional
        The run's seed for the sensor noise (:class:`~meter.as_built.SensorNoise` ``run_seed``).
    """

    def __init__(
        self,
        model_as_built: ModalModel,
        drive: DriveParams,
        lowpass: LowPassParams,
        demodulator: DemodulatorParams,
        sensors: SensorNoiseParams,
        fs_hz: float,
        sensitivity_rad_s_per_kg: float,
        flow_kg_s: float = 0.0,
        initial_frequency_hz: float | None = None,
        design_model: ModalModel | None = None,
        noise_seed: int | None = None,
    ):
        self.model = model_as_built
        self.fs_hz = float(fs_hz)
        self._sim = ModalSimulator(model_as_built, fs_hz, flow_kg_s)
        design = model_as_built if design_model is None else design_model
        self._drive = Drive(drive, fs_hz, actuation_resonance(design, flow_kg_s, fs_hz), initial_frequency_hz)
        self._noise = SensorNoise(sensors, fs_hz, noise_seed)
        self._demod = PhaseDemodulator(lowpass, demodulator, fs_hz, sensitivity_rad_s_per_kg)
        self.valid_from_sample = self._drive.startup_samples + math.ceil(drive.settle_time_s * self.fs_hz)
        self._sample = 0
        self._work = WorkArrays()  # the block's casing inputs and phasor
        self._load_kernels()
        if drive.startup == "steady_state":
            self._sim.set_sinusoid_steady_state(
                self._drive.moment_amplitude, self._drive.period_phase, self._drive.step_rad
            )

    @property
    def plant(self):
        """The drive's plant: the measured one after a sweep start-up, else the design plant."""
        return self._drive.plant

    @property
    def drive(self) -> Drive:
        return self._drive

    @property
    def sensitivity_rad_s_per_kg(self) -> float:
        """S of Eq. 20 the instrument divides Delta phi by [rad s/kg]."""
        return self._demod.sensitivity_rad_s_per_kg

    @property
    def flow_kg_s(self) -> float:
        """The true mass flow through the tube [kg/s]."""
        return self._sim.flow_kg_s

    @property
    def sample_index(self) -> int:
        """Absolute index of the next sample."""
        return self._sample

    def set_flow(self, flow_kg_s: float) -> None:
        """Change the true mass flow [kg/s] from the next sample on."""
        self._sim.set_flow(flow_kg_s)

    @property
    def status(self) -> InstrumentStatus:
        d = self._drive.status
        return InstrumentStatus(
            sample_index=self._sample,
            drive_frequency_hz=self._drive.frequency_hz,
            amplitude_m=d.amplitude_m,
            phase_error_rad=d.phase_error_rad,
            moment_n_m=d.moment_n_m,
            locked=d.locked,
            settled=self._sample >= self.valid_from_sample,
        )

    def _load_kernels(self) -> None:
        """Load (after an install: compile) the compiled kernel now, not in the first block: a call over no
        samples, which changes nothing."""
        modes, casing, q = self._sim.kernel_arrays()
        w, e, e2 = self._work.get("casing", 0, casing.shape[1]), np.empty(0), np.empty((2, 0))
        state, rms, demod = self._noise.stream_state, self._noise.rms_m, self._demod
        fit = self._drive.fit_sums
        loop, gains = self._drive.kernel_loop()
        meter_block(w, 0, 0, 0, self._drive.params.control_period_samples, 1, self.fs_hz, loop, gains, fit,
                    self._drive.kernel_startup(), modes, q, state, rms, demod.lowpass_sos, demod.lowpass_state, e2, e,
                    e, e, e2, np.zeros(5))

    def process(self, a0) -> InstrumentBlock:
        """Run the instrument over one block of casing accelerations.

        Parameters
        ----------
        a0 : (6, n) array
            [a_x, a_y, a_z [m/s^2], alpha_Rx, alpha_Ry, alpha_Rz [rad/s^2]] at the casing origin of the
            model (Eq. 3).
        """
        a0 = np.asarray(a0, dtype=float)
        if a0.ndim != 2 or a0.shape[0] != 6:
            raise ValueError(f"a0 must have shape (6, n), got {a0.shape}")
        if not np.all(np.isfinite(a0)):
            raise ValueError("a0 contains NaN or inf")
        n = a0.shape[1]
        start = self._sample
        s = np.empty((2, n))
        theta = np.empty(n)
        moment = np.empty(n)
        freq = np.empty(n)
        phasor = self._work.get("phasor", 2, n)  # only Delta phi leaves the block
        drive, noise_state, noise_rms, demod = self._drive, self._noise.stream_state, self._noise.rms_m, self._demod
        modes, casing, q = self._sim.kernel_arrays()
        fit = drive.fit_sums
        # The casing part of the block's modal inputs (one matrix product: BLAS), into its work array.
        w = self._work.get("casing", n, casing.shape[1])
        np.matmul(a0.T, casing, out=w)
        period = drive.params.control_period_samples
        pos = 0
        while pos < n:
            # The block in one compiled call with the drive's period steps; it stops early once, where the
            # start-up's record is complete: the drive fits it and designs its loops (and its polarity).
            loop, gains = drive.kernel_loop()
            last = np.zeros(5)
            first = drive.sample_index
            sample = meter_block(w, pos, n, first, period, drive.plant.polarity, self.fs_hz, loop, gains, fit,
                                 drive.kernel_startup(), modes, q, noise_state, noise_rms, demod.lowpass_sos,
                                 demod.lowpass_state, s, moment, freq, theta, phasor, last)
            drive.advanced(sample, last)
            pos += sample - first
        self._sample += n
        index, delta_phi, flow = demod.process_phasor(phasor, n)
        return InstrumentBlock(
            start_sample=start,
            s1=s[0],
            s2=s[1],
            drive_moment=moment,
            drive_frequency_hz=freq,
            reference_phase=theta,
            output_index=index,
            delta_phi=delta_phi,
            flow=flow,
            settled=index >= self.valid_from_sample,
        )
