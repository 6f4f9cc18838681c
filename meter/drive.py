"""The meter's drive loop: the tube oscillates in its actuation mode (mode 3) at resonance.

The drive moment is M_act[k] = s G cos(theta[k]) (s = +-1, the polarity that makes y_act lag the
moment). Two loops, both updated once per fixed control period of ``control_period_samples`` samples
aligned to the absolute sample index (so the drive does not depend on how the signal arrives in
blocks), keep the tube on resonance at a constant amplitude, as Section 3.2.1 and Eq. 27 require:

* a phase-locked loop adjusts the drive frequency until the actuation displacement y_act lags the drive
  moment by 90 degrees (resonance);
* an amplitude loop adjusts G until |y_act| equals the set-point ``amplitude_m``.

Phase detector: over each control period, y_act is fitted (least squares) with the drive's own
reference, y_act ~ b sin(theta) + a cos(theta); then |y_act| = hypot(a, b) and the phase error is
e = atan2(a, b) (zero at resonance, positive below it). The fit, unlike a plain mixing average, has
no ripple at 2 f3 even though a 10 ms period holds less than one drive cycle.

Loop design. Near resonance the complex envelope E of the actuation mode obeys
E' = -(sigma + i Delta) E + forcing, with sigma = zeta_3 omega_3 the mode's decay rate and Delta the
drive detuning. Hence the phase error responds to a frequency change as -Delta / (s + sigma) and the
amplitude to a moment change as sigma |H| / (s + sigma), |H| = |y_act / M_act| at resonance. Each loop
is a PI controller placed so that the closed loop has a critically damped pole pair at
omega_n = 2 pi f_bw: for the PLL Kp = 2 omega_n - sigma, Ki = omega_n^2 (Delta = Kp e + Ki int e,
[rad/s per rad]); for the amplitude loop Kp = (2 omega_n / sigma - 1) / |H|, Ki = omega_n^2 / (sigma |H|)
[N m per m]. (Cancelling the plant pole with the PI zero instead would leave a mode that decays with
sigma only, ~0.9 s, whenever the start is not exactly steady.) Start-up values come from the model
(:func:`actuation_resonance`): the PLL starts at the model's resonance and G at its steady-state value
|y_act|_set / |H|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from meter.modal import ModalModel
from paramdoc import documented, param

#: The PLL holds its frequency while the measured amplitude is below this fraction of the set-point
#: (at start-up from rest the phase of a vanishing oscillation is meaningless).
PLL_MIN_AMPLITUDE_FRACTION = 0.05

#: :func:`actuation_resonance` searches the 90-degree point within f3 (1 +- this).
RESONANCE_SEARCH_HALF_WIDTH = 0.05

#: Loop bandwidths must stay below this fraction of the update rate fs / control_period_samples (the
#: continuous-time design above ignores the one-period measurement delay).
MAX_BANDWIDTH_FRACTION_OF_UPDATE_RATE = 0.1


@documented
@dataclass(frozen=True)
class DriveParams:
    """Drive loop (config ``[meter.drive]``): PLL on the actuation mode (mode 3) and amplitude control (Eq. 27)."""

    amplitude_m: float = param(
        5.0e-6, "m",
        "Set-point of the actuation displacement amplitude |y_act| (Eq. 27). Not published; a few um is "
        "typical of small optical-readout meters.",
    )
    control_period_samples: int = param(
        1200, "-",
        "Samples per control period; both loops update once per period, aligned to the absolute sample "
        "index (1200 = 50 ms at 24 kHz: a 20 Hz update, ten times the loop bandwidths).",
    )
    pll_bandwidth_hz: float = param(
        1.0, "Hz", "PLL bandwidth f_bw: the closed loop has a critically damped pole pair at 2 pi f_bw."
    )
    amplitude_bandwidth_hz: float = param(0.5, "Hz", "Amplitude-loop bandwidth f_bw, likewise.")
    max_moment_factor: float = param(
        5.0, "-", "Actuator limit: the drive moment G never exceeds this times the model's steady-state moment."
    )
    lock_phase_tolerance_rad: float = param(
        0.02, "rad",
        "The drive reports locked when |phase error| is below this (sensor noise alone scatters the "
        "per-period phase by ~3e-3 rad) and ...",
    )
    lock_amplitude_tolerance: float = param(0.01, "-", "... | |y_act| / set-point - 1 | is below this.")
    settle_time_s: float = param(
        1.0, "s", "Outputs count as valid (InstrumentBlock.settled) from this time after start on."
    )
    start_in_steady_state: bool = param(
        True, "",
        "true: the tube starts on its steady-state oscillation at the start frequency, as a meter that has "
        "been running before the record starts; false: from rest (both loops then lock within ~2 s, also "
        "from a start 1.3 Hz off the resonance).",
    )
    def __post_init__(self) -> None:
        for name in (
            "amplitude_m",
            "pll_bandwidth_hz",
            "amplitude_bandwidth_hz",
            "lock_phase_tolerance_rad",
            "lock_amplitude_tolerance",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if not (isinstance(self.max_moment_factor, int | float) and self.max_moment_factor > 1):
            raise ValueError(f"max_moment_factor must exceed 1, got {self.max_moment_factor!r}")
        if not (isinstance(self.settle_time_s, int | float) and self.settle_time_s >= 0):
            raise ValueError(f"settle_time_s must be >= 0, got {self.settle_time_s!r}")
        n = self.control_period_samples
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 2):
            raise ValueError(f"control_period_samples must be an integer >= 2, got {n!r}")
        if not isinstance(self.start_in_steady_state, bool):
            raise ValueError(f"start_in_steady_state must be a bool, got {self.start_in_steady_state!r}")


@dataclass(frozen=True)
class DrivePlant:
    """What the drive needs to know about the tube, from the model.

    Parameters
    ----------
    frequency_hz : float
        Drive frequency at which y_act lags the moment by 90 degrees [Hz].
    gain_m_per_n_m : float
        |y_act / M_act| there [m per N m].
    decay_rate_s : float
        sigma = -Re(lambda) of the actuation mode [1/s].
    polarity : int
        +1 or -1: the sign of the moment that makes y_act lag (rather than lead) by 90 degrees.
    """

    frequency_hz: float
    gain_m_per_n_m: float
    decay_rate_s: float
    polarity: int


def _y_act_response(model: ModalModel, flow_kg_s: float, fs_hz: float | None):
    A, B, C, D = model.state_space(flow_kg_s, outputs="act_cor")
    if fs_hz is None:
        eye = np.eye(A.shape[0])

        def h(f_hz: float) -> complex:
            return complex(C[0] @ np.linalg.solve(2j * np.pi * f_hz * eye - A, B[:, 0]))

        return A, h
    Ad, Bd, _, _, _ = signal.cont2discrete((A, B, C, D), 1.0 / fs_hz, method="zoh")
    eye = np.eye(Ad.shape[0])

    def h_sampled(f_hz: float) -> complex:
        z = np.exp(2j * np.pi * f_hz / fs_hz)
        return complex(C[0] @ np.linalg.solve(z * eye - Ad, Bd[:, 0]))

    return A, h_sampled


def actuation_resonance(model: ModalModel, flow_kg_s: float = 0.0, fs_hz: float | None = None) -> DrivePlant:
    """The actuation mode's phase resonance of ``model`` at ``flow_kg_s``, from its harmonic response.

    The actuation mode is the first mode of type ``"actuation"`` (mode 3 in Table 1). The response
    H(f) = y_act / M_act of Eq. 8 is searched for Re(s H) = 0 within f3 (1 +- 5 %).

    Parameters
    ----------
    model : ModalModel
    flow_kg_s : float
        Mass flow [kg/s].
    fs_hz : float, optional
        If given, the response of the sampled system (zero-order-hold moment, sensors read at the
        samples) as the digital drive sees it: the hold's half-sample delay moves the 90-degree point
        by about -sigma (pi f3 / fs) / (2 pi) (-2 mHz at 88 Hz and 24 kHz). Otherwise the continuous
        response.
    """
    if "actuation" not in model.mode_types:
        raise ValueError(f"model {model.name!r} has no mode of type 'actuation'")
    if fs_hz is not None and not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be positive, got {fs_hz}")
    f3 = float(model.frequencies_hz[model.mode_types.index("actuation")])
    A, h = _y_act_response(model, flow_kg_s, fs_hz)
    h3 = h(f3)
    if h3 == 0:
        raise ValueError("the actuator does not move y_act at the actuation mode")
    polarity = 1 if h3.imag < 0 else -1
    lo, hi = f3 * (1 - RESONANCE_SEARCH_HALF_WIDTH), f3 * (1 + RESONANCE_SEARCH_HALF_WIDTH)
    try:
        f_res = optimize.brentq(lambda f: (polarity * h(f)).real, lo, hi, xtol=1e-9, rtol=1e-14)
    except ValueError as exc:
        raise ValueError(f"no 90-degree point of y_act/M_act within [{lo:.3f}, {hi:.3f}] Hz") from exc
    lam = np.linalg.eigvals(A)
    sigma = -float(lam[np.argmin(np.abs(lam - 2j * np.pi * f_res))].real)
    return DrivePlant(
        frequency_hz=float(f_res), gain_m_per_n_m=abs(h(f_res)), decay_rate_s=sigma, polarity=polarity
    )


@dataclass(frozen=True)
class DriveSegment:
    """The drive over the next samples of the current control period (see :meth:`Drive.next_segment`).

    ``moment[j] = amplitude cos(phase0 + step (offset + j))``; ``phase`` is the reference phase theta
    [rad], ``sin`` and ``cos`` its sine and cosine.
    """

    offset: int
    amplitude: float
    phase0: float
    step: float
    phase: np.ndarray
    sin: np.ndarray
    cos: np.ndarray
    moment: np.ndarray

    @property
    def length(self) -> int:
        return self.phase.size


@dataclass(frozen=True)
class DriveStatus:
    """State of the drive after the last completed control period.

    Attributes: ``sample_index`` (absolute index of the next sample), ``frequency_hz`` (drive frequency),
    ``amplitude_m`` (measured |y_act|), ``phase_error_rad``, ``moment_n_m`` (G), ``locked``.
    """

    sample_index: int
    frequency_hz: float
    amplitude_m: float
    phase_error_rad: float
    moment_n_m: float
    locked: bool


class Drive:
    """The drive controller: reference phase, drive moment and the two loops.

    Use: take :meth:`next_segment` (never crossing a control-period boundary), apply its moment to the
    tube, then hand the measured y_act over the same samples to :meth:`observe`; at the end of each
    period the loops update.

    Parameters
    ----------
    params : DriveParams
    fs_hz : float
        Sample rate [Hz].
    plant : DrivePlant
        From :func:`actuation_resonance` on the instrument's model (with ``fs_hz``).
    initial_frequency_hz : float, optional
        Start frequency of the PLL [Hz]; default ``plant.frequency_hz``.
    """

    def __init__(self, params: DriveParams, fs_hz: float, plant: DrivePlant, initial_frequency_hz=None):
        if not (np.isfinite(fs_hz) and fs_hz > 0):
            raise ValueError(f"fs_hz must be positive, got {fs_hz}")
        update_rate = fs_hz / params.control_period_samples
        for name in ("pll_bandwidth_hz", "amplitude_bandwidth_hz"):
            if getattr(params, name) > MAX_BANDWIDTH_FRACTION_OF_UPDATE_RATE * update_rate:
                raise ValueError(
                    f"{name} = {getattr(params, name)} Hz is not far below the update rate {update_rate} Hz"
                )
        f0 = plant.frequency_hz if initial_frequency_hz is None else float(initial_frequency_hz)
        if not (np.isfinite(f0) and 0 < f0 < fs_hz / 2):
            raise ValueError(f"initial_frequency_hz must lie in (0, fs/2), got {f0}")
        self.params = params
        self.plant = plant
        self.fs_hz = float(fs_hz)
        self._period = params.control_period_samples
        self._t_period = params.control_period_samples / self.fs_hz
        sigma = plant.decay_rate_s
        for name in ("pll_bandwidth_hz", "amplitude_bandwidth_hz"):
            if 4 * np.pi * getattr(params, name) <= sigma:
                raise ValueError(
                    f"{name} = {getattr(params, name)} Hz is below sigma/(4 pi) = {sigma / (4 * np.pi):.4g} Hz"
                )
        w_pll = 2 * np.pi * params.pll_bandwidth_hz
        w_amp = 2 * np.pi * params.amplitude_bandwidth_hz
        self._kp_pll = 2 * w_pll - sigma
        self._ki_pll = w_pll**2
        self._kp_amp = (2 * w_amp / sigma - 1) / plant.gain_m_per_n_m
        self._ki_amp = w_amp**2 / (sigma * plant.gain_m_per_n_m)
        self.steady_state_moment_n_m = params.amplitude_m / plant.gain_m_per_n_m
        self._g_max = params.max_moment_factor * self.steady_state_moment_n_m
        self._arange = np.arange(self._period, dtype=float)
        # Loop states.
        self._omega_int = 2 * np.pi * f0  # PLL integrator [rad/s]
        self._omega = self._omega_int  # frequency used in the current period [rad/s]
        self._g_int = self.steady_state_moment_n_m
        self._gain = self.steady_state_moment_n_m
        self._phase0 = 0.0  # reference phase at the start of the current period [rad]
        self._sample = 0
        self._acc = [0.0] * 5  # sums of y sin, y cos, sin^2, sin cos, cos^2 over the period
        self._status = DriveStatus(0, f0, float("nan"), float("nan"), self._gain, False)

    # ------------------------------------------------------------------ state
    @property
    def sample_index(self) -> int:
        """Absolute index of the next sample."""
        return self._sample

    @property
    def period_offset(self) -> int:
        """Position of the next sample within its control period."""
        return self._sample % self._period

    @property
    def frequency_hz(self) -> float:
        """Drive frequency of the current control period [Hz]."""
        return self._omega / (2 * np.pi)

    @property
    def moment_amplitude(self) -> float:
        """Signed moment amplitude s G of the current period [N m]."""
        return self.plant.polarity * self._gain

    @property
    def step_rad(self) -> float:
        """Reference phase advance per sample in the current period [rad]."""
        return self._omega / self.fs_hz

    @property
    def period_phase(self) -> float:
        """Reference phase at the start of the current control period [rad]."""
        return self._phase0

    @property
    def status(self) -> DriveStatus:
        return self._status

    # ------------------------------------------------------------------ signal path
    def next_segment(self, max_length: int) -> DriveSegment:
        """The next ``min(max_length, samples left in the period)`` samples of reference and moment."""
        offset = self.period_offset
        length = min(int(max_length), self._period - offset)
        if length <= 0:
            raise ValueError(f"max_length must be positive, got {max_length}")
        step = self.step_rad
        phase = self._phase0 + step * self._arange[offset : offset + length]
        c = np.cos(phase)
        amp = self.moment_amplitude
        return DriveSegment(offset, amp, self._phase0, step, phase, np.sin(phase), c, amp * c)

    def observe(self, segment: DriveSegment, y_act) -> None:
        """Feed the measured y_act [m] over ``segment``'s samples; updates the loops at a period end."""
        if segment.offset != self.period_offset:
            raise ValueError("segment does not start at the drive's next sample")
        y = np.asarray(y_act, dtype=float)
        if y.shape != segment.phase.shape:
            raise ValueError(f"y_act must have shape ({segment.length},), got {y.shape}")
        sn, cs = segment.sin, segment.cos
        acc = self._acc
        acc[0] += float(np.dot(sn, y))
        acc[1] += float(np.dot(cs, y))
        acc[2] += float(np.dot(sn, sn))
        acc[3] += float(np.dot(sn, cs))
        acc[4] += float(np.dot(cs, cs))
        self._sample += segment.length
        if self.period_offset == 0:
            self._end_period()

    def _end_period(self) -> None:
        p = self.params
        ys, yc, ss, sc, cc = self._acc
        self._acc = [0.0] * 5
        det = ss * cc - sc * sc
        b = (cc * ys - sc * yc) / det  # least-squares fit y ~ b sin(theta) + a cos(theta)
        a = (ss * yc - sc * ys) / det
        amplitude = math.hypot(a, b)
        error = math.atan2(a, b)
        # Advance the reference phase with the frequency used in the period just ended.
        self._phase0 = math.fmod(self._phase0 + self._omega * self._t_period, 2 * math.pi)
        if amplitude >= PLL_MIN_AMPLITUDE_FRACTION * p.amplitude_m:
            self._omega_int += self._ki_pll * self._t_period * error
            self._omega = self._omega_int + self._kp_pll * error
        amp_error = p.amplitude_m - amplitude
        demand = self._g_int + self._kp_amp * amp_error
        # Anti-windup: the integrator holds while the actuator limit stops the moment following it.
        if not ((demand >= self._g_max and amp_error > 0) or (demand <= 0.0 and amp_error < 0)):
            self._g_int = min(max(self._g_int + self._ki_amp * self._t_period * amp_error, 0.0), self._g_max)
        self._gain = min(max(self._g_int + self._kp_amp * amp_error, 0.0), self._g_max)
        locked = (
            abs(error) < p.lock_phase_tolerance_rad
            and abs(amplitude / p.amplitude_m - 1) < p.lock_amplitude_tolerance
        )
        self._status = DriveStatus(self._sample, self.frequency_hz, amplitude, error, self._gain, locked)
