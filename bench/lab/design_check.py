"""Time-domain check of a design: its virtual instrument under a synthetic casing vibration vs Eq. 29.

The meter alone (tube, drive loop on the actuation mode, demodulator; no platform) is built on the design's
modal model with no as-built deviations, calibrated with the design's own S. Its casing gets a stationary
Gaussian acceleration shaped to the disturbance's six-direction PSD (:class:`stewart.excitation.FloorVibration`:
white noise through a frequency-sampled FIR, overlap-add in fixed chunks, so the record does not depend on
the block size). The RMS of the measured Delta-phi after ``discard_s`` is set against Eq. 29 for the same
design, low-pass and drive amplitude, evaluated on the disturbance's PSD and on the PSD the FIR realises
(the second separates the shaping filter's own error from the model's). Memory stays bounded: Delta-phi
is reduced to running sums block by block.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, replace

import numpy as np

from bench.compare_params import DesignCheckParams
from estimator.rms_error import PhaseErrorParams, rms_phase_error
from meter.as_built import SensorNoiseParams
from meter.coriolis_modes import sensitivity_harmonic
from meter.demodulator import DemodulatorParams
from meter.drive import DriveParams, startup_samples
from meter.instrument import MeterInstrument
from meter.lowpass import LowPassParams
from meter.modal import ModalModel
from stewart.excitation import FloorVibration, FloorVibrationParams


@dataclass(frozen=True)
class DesignCheckResult:
    """Measured against predicted RMS Delta-phi of one design.

    Attributes
    ----------
    measured_sigma_rad : float
        RMS of Delta-phi about its mean over the kept record [rad].
    measured_mean_rad : float
        Mean Delta-phi over the kept record [rad] (zero flow: a bias, not part of the RMS).
    predicted_sigma_rad : float
        Eq. 29 on the disturbance's PSD [rad].
    predicted_realised_sigma_rad : float
        Eq. 29 on the PSD the shaping FIR realises [rad].
    duration_s : float
        Length of the kept record [s].
    n_samples : int
        Delta-phi samples kept.
    drive_frequency_hz : float
        The drive loop's frequency at the end [Hz].
    locked : bool
        The drive loop reported lock at the end.
    """

    measured_sigma_rad: float
    measured_mean_rad: float
    predicted_sigma_rad: float
    predicted_realised_sigma_rad: float
    duration_s: float
    n_samples: int
    drive_frequency_hz: float
    locked: bool

    @property
    def ratio(self) -> float:
        """measured / predicted (on the disturbance's PSD) [-]."""
        return self.measured_sigma_rad / self.predicted_sigma_rad


def check_design(
    model: ModalModel,
    f_hz: np.ndarray,
    phi: np.ndarray,
    check: DesignCheckParams,
    phase_error: PhaseErrorParams,
    lowpass: LowPassParams,
    drive: DriveParams,
    demodulator: DemodulatorParams,
    sensors: SensorNoiseParams,
) -> DesignCheckResult:
    """Run the check (see module docstring); ``phi`` is a (6, nf) auto-spectrum about the model's origin.

    The instrument runs at ``phase_error.sample_rate_hz`` with the drive set-point as its |y_act|: the
    prediction uses ``phase_error.drive_amplitude_m``, so the two must agree (they do by default).
    """
    f = np.asarray(f_hz, dtype=float)
    p = np.asarray(phi, dtype=float)
    if p.shape != (6, f.size):
        raise ValueError(f"the time-domain check takes auto-spectra phi (6, {f.size}), got {p.shape}")
    if not np.isclose(drive.amplitude_m, phase_error.drive_amplitude_m, rtol=1e-9):
        raise ValueError(f"meter.drive.amplitude_m ({drive.amplitude_m} m) differs from "
                         f"analysis.phase_error.drive_amplitude_m ({phase_error.drive_amplitude_m} m)")
    fs = phase_error.sample_rate_hz
    keep = f > 0
    gen = FloorVibration(FloorVibrationParams(seed=check.seed, numtaps=check.numtaps, f_hz=f[keep], psd=p[:, keep]), fs)
    s = sensitivity_harmonic(model)
    noise = sensors if check.sensor_noise else replace(sensors, noise_asd_m_per_rthz=0.0)
    inst = MeterInstrument(model, drive, lowpass, demodulator, noise, fs, s)
    # The drive's start-up (sweep, ring-down) and settling are left out as well as discard_s.
    start = max(int(round(check.discard_s * fs)), startup_samples(drive, fs) + math.ceil(drive.settle_time_s * fs))
    total = start + int(round(check.duration_s * fs))
    n_kept, acc, acc2 = 0, 0.0, 0.0
    pos = 0
    while pos < total:
        n = min(check.block_size, total - pos)
        out = inst.process(gen.next(n))
        d = out.delta_phi[out.output_index >= start]
        n_kept += d.size
        acc += float(d.sum())
        acc2 += float(np.dot(d, d))
        pos += n
    if n_kept < 2:
        raise ValueError("the check kept fewer than two Delta-phi samples: lengthen duration_s")
    mean = acc / n_kept
    sigma = float(np.sqrt(max(acc2 / n_kept - mean**2, 0.0)))
    predicted = rms_phase_error(model, f, p, phase_error, lowpass).sigma_rad
    realised = rms_phase_error(model, f, gen.psd_at(f), phase_error, lowpass).sigma_rad
    st = inst.status
    return DesignCheckResult(
        measured_sigma_rad=sigma, measured_mean_rad=mean, predicted_sigma_rad=predicted,
        predicted_realised_sigma_rad=realised, duration_s=(total - start) / fs, n_samples=n_kept,
        drive_frequency_hz=st.drive_frequency_hz, locked=st.locked,
    )
