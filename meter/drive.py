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
sigma only, ~0.9 s, whenever the start is not exactly steady.)

Start-up (``startup = "sweep"``, the default), as meter electronics start a tube they do not know:

1. sweep: from rest, a stepped linear chirp of constant moment amplitude (the design plant's
   steady-state moment times ``sweep_moment_factor``) from f3_nom (1 - w) to f3_nom (1 + w), one
   frequency per control period, over ``sweep_time_s`` (w = ``search_half_width``; f3_nom from the
   design, i.e. the NOMINAL model: the search range is the only thing the design sets);
2. ring-down: moment off for ``ring_time_s``, so that the record holds the tube's whole response;
3. from the recorded moment and y_act: H(f) = Y(f) / M(f) by FFT of the whole record (exact for a
   linear tube whatever the sweep rate), the response peak within the range, and a one-mode rational fit
   H ~ (b1 s + b0) / (s^2 + a1 s + a0) (Levy's linear least squares) over +-8 design half-widths
   around it: the 90-degree point, |H| there, sigma = a1 / 2 and the polarity. These measured values
   design both loops and set the start frequency and moment;
4. lock: the loops run from the (nearly rung-down) state; they lock within ~2 s.

The start-up lasts :func:`startup_samples` samples (sweep + ring-down, whole control periods); the
outputs count as settled ``settle_time_s`` later. ``"steady_state"`` and ``"rest"`` skip the search and
design the loops from the plant passed in (which then has to be the tube's own: library tests only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from dsp_kernels import drive_loop as dl
from dsp_kernels.drive_loop import G_INT, GAIN, OMEGA, OMEGA_INT, PHASE0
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

#: Start-up procedures of :class:`DriveParams`.
STARTUPS = ("sweep", "steady_state", "rest")

#: The start-up fit uses the FRF within this many design half-power half-widths (sigma / 2 pi) of the peak.
FIT_HALF_WIDTHS = 8.0

#: ... and at least this many FRF lines.
FIT_MIN_LINES = 7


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
        5.0, "-", "Actuator limit: the drive moment G never exceeds this times the steady-state moment of the plant "
        "the loops are designed from (the measured one after a sweep start-up)."
    )
    lock_phase_tolerance_rad: float = param(
        0.02, "rad",
        "The drive reports locked when |phase error| is below this (sensor noise alone scatters the "
        "per-period phase by ~3e-3 rad) and ...",
    )
    lock_amplitude_tolerance: float = param(0.01, "-", "... | |y_act| / set-point - 1 | is below this.")
    settle_time_s: float = param(
        3.0, "s",
        "Outputs count as valid (InstrumentBlock.settled) from this time after the end of the start-up "
        "on (from rest the loops lock within ~2 s).",
    )
    startup: str = param(
        "sweep", "",
        '"sweep": from rest, find the resonance from the signals (chirp over the search range, FFT of the '
        'moment and y_act, one-mode fit), then lock, as meter electronics start up; "steady_state": start '
        "on the steady-state oscillation of the plant passed in (the instrument's design model); \"rest\": "
        "from rest with that plant's loop design. The last two know the tube from a model: library tests only.",
    )
    search_half_width: float = param(
        0.1, "-",
        "Sweep range f3_nom (1 +- this), f3_nom the design (nominal) model's actuation resonance: wide enough "
        "for a built tube whose f3 is several % off the design (Table 1: 88.3 Hz built, 87.0 Hz model).",
    )
    sweep_time_s: float = param(
        4.0, "s", "Length of the start-up chirp over the search range (stepped once per control period)."
    )
    ring_time_s: float = param(
        4.0, "s",
        "Moment off after the chirp, recorded with it: the tube rings down by exp(-sigma t) (~1 % after 4 s "
        "at 88 Hz, zeta 0.002), so the FFT of the whole record sees its whole response; the record length "
        "(sweep + ring) sets the FRF's resolution (1/8 s = 0.125 Hz).",
    )
    sweep_moment_factor: float = param(
        1.0, "-",
        "Moment amplitude of the chirp relative to the design plant's steady-state moment (a chirp stays "
        "below the steady-state amplitude at resonance).",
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
        if self.startup not in STARTUPS:
            raise ValueError(f"startup must be one of {STARTUPS}, got {self.startup!r}")
        if not (isinstance(self.search_half_width, int | float) and 0 < self.search_half_width < 0.5):
            raise ValueError(f"search_half_width must lie in (0, 0.5), got {self.search_half_width!r}")
        for name in ("sweep_time_s", "ring_time_s", "sweep_moment_factor"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")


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


def startup_samples(params: DriveParams, fs_hz: float) -> int:
    """Samples the start-up takes (sweep + ring-down, each rounded up to whole control periods); 0
    unless ``params.startup == "sweep"``."""
    if params.startup != "sweep":
        return 0
    n = params.control_period_samples
    return n * (math.ceil(params.sweep_time_s * fs_hz / n) + math.ceil(params.ring_time_s * fs_hz / n))


def sweep_range_hz(params: DriveParams, design: DrivePlant) -> tuple[float, float]:
    """The start-up search range f3_nom (1 -+ ``search_half_width``) [Hz]."""
    w = params.search_half_width
    return design.frequency_hz * (1 - w), design.frequency_hz * (1 + w)


def resonance_from_record(moment, y_act, fs_hz: float, band_hz: tuple[float, float],
                          design: DrivePlant) -> DrivePlant:
    """The actuation resonance measured from a start-up record (moment in, y_act out).

    Parameters
    ----------
    moment, y_act : (n,) arrays
        Drive moment M_act [N m] and measured y_act [m] over the whole record (the tube at rest before
        it, rung down at its end).
    fs_hz : float
        Sample rate [Hz].
    band_hz : (2,) floats
        The swept range [Hz]: the response peak is searched there.
    design : DrivePlant
        The design (nominal) plant: its decay rate sets the fit window only.

    Returns
    -------
    DrivePlant
        The 90-degree point of the fitted one-mode response, |H| there, sigma = a1 / 2, the polarity.

    Raises
    ------
    RuntimeError
        No resonance inside the range (the peak at its edge, or the fitted resonance within a fit
        window of an edge), or a fit without a damped resonance.
    """
    m = np.asarray(moment, dtype=float)
    y = np.asarray(y_act, dtype=float)
    f = np.fft.rfftfreq(m.size, 1.0 / fs_hz)
    band = (f >= band_hz[0]) & (f <= band_hz[1])
    idx = np.flatnonzero(band)
    h = np.fft.rfft(y)[idx] / np.fft.rfft(m)[idx]
    k = int(np.argmax(np.abs(h)))
    half = max(FIT_HALF_WIDTHS * design.decay_rate_s / (2 * np.pi), 0.5 * FIT_MIN_LINES * (f[1] - f[0]))
    if k in (0, idx.size - 1):
        raise RuntimeError(f"drive start-up: no resonance of y_act/M_act inside the search range "
                           f"[{band_hz[0]:.2f}, {band_hz[1]:.2f}] Hz (the peak is at its edge, {f[idx[k]]:.2f} Hz)")
    f_peak = f[idx[k]]
    near = np.abs(f[idx] - f_peak) <= half
    w0 = 2 * np.pi * f_peak
    s = 2j * np.pi * f[idx][near] / w0  # normalised Laplace variable
    hn = h[near]
    # Levy: a1 s H + a0 H - b1 s - b0 = -s^2 H, real unknowns [a1, a0, b1, b0].
    cols = np.column_stack([s * hn, hn, -s, -np.ones_like(s)])
    rhs = -(s**2) * hn
    x, *_ = np.linalg.lstsq(np.vstack([cols.real, cols.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)
    a1, a0, b1, b0 = x
    if not (a1 > 0 and a0 > 0):
        raise RuntimeError(f"drive start-up: the fit near {f_peak:.2f} Hz gives no damped resonance")

    def fitted(f_hz: float) -> complex:
        sn = 2j * np.pi * f_hz / w0
        return complex((b1 * sn + b0) / (sn**2 + a1 * sn + a0))

    fn = math.sqrt(a0) * f_peak
    if not (band_hz[0] + half <= fn <= band_hz[1] - half):
        raise RuntimeError(f"drive start-up: no resonance of y_act/M_act inside the search range "
                           f"[{band_hz[0]:.2f}, {band_hz[1]:.2f}] Hz (the fit puts it at {fn:.2f} Hz)")
    polarity = 1 if fitted(fn).imag < 0 else -1
    lo, hi = f_peak - half, f_peak + half
    try:
        f_res = optimize.brentq(lambda fr: (polarity * fitted(fr)).real, lo, hi, xtol=1e-9, rtol=1e-14)
    except ValueError:
        f_res = fn
    return DrivePlant(frequency_hz=float(f_res), gain_m_per_n_m=abs(fitted(f_res)),
                      decay_rate_s=float(0.5 * a1 * w0), polarity=polarity)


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
    """The drive controller: reference phase, drive moment, the start-up search and the two loops.

    Use: take :meth:`next_segment` (never crossing a control-period boundary), apply its moment to the
    tube, then hand the measured y_act over the same samples to :meth:`observe`; at the end of each
    period the loops update.

    Parameters
    ----------
    params : DriveParams
    fs_hz : float
        Sample rate [Hz].
    plant : DrivePlant
        The design plant, from :func:`actuation_resonance` on the design (nominal) model with ``fs_hz``.
        With ``startup = "sweep"`` it sets only the search range, the sweep moment and the fit window;
        the loops are designed from the measured plant (:attr:`measured_plant`). Otherwise it designs
        the loops directly.
    initial_frequency_hz : float, optional
        Start frequency of the PLL [Hz] (``"steady_state"``/``"rest"`` start-ups); default
        ``plant.frequency_hz``.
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
        self.design_plant = plant
        self.fs_hz = float(fs_hz)
        self._period = params.control_period_samples
        self._t_period = params.control_period_samples / self.fs_hz
        self._check_bandwidths(plant)
        self._arange = np.arange(self._period, dtype=float)
        self.startup_samples = startup_samples(params, self.fs_hz)
        self.measured_plant: DrivePlant | None = None
        # The loops' state (reference phase at the period start [rad], frequency of the period and PLL
        # integrator [rad/s], amplitude integrator and moment G [N m]) and constants, as the compiled
        # period step (:mod:`dsp_kernels.drive_loop`) takes them.
        self._loop = np.zeros(dl.LOOP_SIZE)
        self._gains = np.zeros(dl.GAINS_SIZE)
        self._gains[dl.T_PERIOD] = self._t_period
        self._gains[dl.AMPLITUDE_M] = params.amplitude_m
        self._gains[dl.PLL_MIN_AMPLITUDE_M] = PLL_MIN_AMPLITUDE_FRACTION * params.amplitude_m
        self._gains[dl.LOCK_PHASE_RAD] = params.lock_phase_tolerance_rad
        self._gains[dl.LOCK_AMPLITUDE] = params.lock_amplitude_tolerance
        self._sample = 0
        self._acc = np.zeros(5)  # sums of y sin, y cos, sin^2, sin cos, cos^2 over the period
        self.plant = plant
        # the start-up's sweep (Hz per period), moment [N m] and record (moment, y_act); none without one
        self._sweep_f, self._sweep_moment = np.zeros(0), 0.0
        self._record_m = self._record_y = np.empty(0)
        if self.startup_samples:
            self.sweep_range_hz = sweep_range_hz(params, plant)
            n_sweep = math.ceil(params.sweep_time_s * self.fs_hz / self._period)
            lo, hi = self.sweep_range_hz
            self._sweep_f = lo + (hi - lo) * (np.arange(n_sweep) + 0.5) / n_sweep
            self._record_m = np.zeros(self.startup_samples)
            self._record_y = np.zeros(self.startup_samples)
            self._sweep_moment = params.sweep_moment_factor * params.amplitude_m / plant.gain_m_per_n_m
            self._design_loops(plant, float(self._sweep_f[0]))  # replaced by the measured plant's
            self._loop[GAIN] = self._sweep_moment
        else:
            self._design_loops(plant, f0)
        self._status = DriveStatus(0, self.frequency_hz, float("nan"), float("nan"), self.moment_n_m, False)

    def _check_bandwidths(self, plant: DrivePlant) -> None:
        for name in ("pll_bandwidth_hz", "amplitude_bandwidth_hz"):
            if 4 * np.pi * getattr(self.params, name) <= plant.decay_rate_s:
                raise ValueError(f"{name} = {getattr(self.params, name)} Hz is below sigma/(4 pi) = "
                                 f"{plant.decay_rate_s / (4 * np.pi):.4g} Hz")

    def _design_loops(self, plant: DrivePlant, f0_hz: float) -> None:
        """PI gains from ``plant`` (module docstring), loop states at ``f0_hz`` and the steady moment."""
        p = self.params
        sigma = plant.decay_rate_s
        w_pll = 2 * np.pi * p.pll_bandwidth_hz
        w_amp = 2 * np.pi * p.amplitude_bandwidth_hz
        g = self._gains
        g[dl.KP_PLL] = 2 * w_pll - sigma
        g[dl.KI_PLL] = w_pll**2
        g[dl.KP_AMP] = (2 * w_amp / sigma - 1) / plant.gain_m_per_n_m
        g[dl.KI_AMP] = w_amp**2 / (sigma * plant.gain_m_per_n_m)
        self.steady_state_moment_n_m = p.amplitude_m / plant.gain_m_per_n_m
        g[dl.G_MAX] = p.max_moment_factor * self.steady_state_moment_n_m
        self._loop[OMEGA_INT] = 2 * np.pi * f0_hz  # PLL integrator [rad/s]
        self._loop[OMEGA] = self._loop[OMEGA_INT]  # frequency used in the current period [rad/s]
        self._loop[G_INT] = self.steady_state_moment_n_m
        self._loop[GAIN] = self.steady_state_moment_n_m

    @property
    def starting(self) -> bool:
        """True while the start-up search (sweep and ring-down) runs."""
        return self._sample < self.startup_samples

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
        return float(self._loop[OMEGA] / (2 * np.pi))

    @property
    def moment_amplitude(self) -> float:
        """Signed moment amplitude s G of the current period [N m]."""
        return float(self.plant.polarity * self._loop[GAIN])

    @property
    def moment_n_m(self) -> float:
        """Moment amplitude G of the current period [N m] (without the polarity)."""
        return float(self._loop[GAIN])

    @property
    def step_rad(self) -> float:
        """Reference phase advance per sample in the current period [rad]."""
        return float(self._loop[OMEGA] / self.fs_hz)

    @property
    def period_phase(self) -> float:
        """Reference phase at the start of the current control period [rad]."""
        return float(self._loop[PHASE0])

    @property
    def status(self) -> DriveStatus:
        return self._status

    # ------------------------------------------------------------------ signal path
    def next_segment(self, max_length: int) -> DriveSegment:
        """The next ``min(max_length, samples left in the period)`` samples of reference and moment."""
        offset, length, amp, phase0, step = self.next_segment_parameters(max_length)
        phase = phase0 + step * self._arange[offset : offset + length]
        c = np.cos(phase)
        return DriveSegment(offset, amp, phase0, step, phase, np.sin(phase), c, amp * c)

    def next_segment_parameters(self, max_length: int) -> tuple[int, int, float, float, float]:
        """What :meth:`next_segment` returns, without its arrays: (offset, length, amplitude, phase0, step).

        For callers that form the reference themselves (the instrument's compiled kernel): the moment is
        ``amplitude cos(phase0 + step j)``, j = offset .. offset + length - 1; they add the phase
        detector's sums to :attr:`fit_sums` and then call :meth:`advance`.
        """
        offset = self._sample % self._period
        length = min(int(max_length), self._period - offset)
        if length <= 0:
            raise ValueError(f"max_length must be positive, got {max_length}")
        loop = self._loop
        return offset, length, self.plant.polarity * loop[GAIN], loop[PHASE0], loop[OMEGA] / self.fs_hz

    @property
    def fit_sums(self) -> np.ndarray:
        """The phase detector's running sums over the current period, (5,) [y sin, y cos, sin^2, sin cos,
        cos^2] of y_act [m] and the reference: callers of :meth:`next_segment_parameters` add to it in place."""
        return self._acc

    def _fit_record(self) -> None:
        """The start-up record is complete: measure the plant from it and start the loops."""
        measured = resonance_from_record(self._record_m, self._record_y, self.fs_hz, self.sweep_range_hz,
                                         self.design_plant)
        self._check_bandwidths(measured)
        self.measured_plant = self.plant = measured
        self._design_loops(measured, measured.frequency_hz)
        self._record_m = self._record_y = np.empty(0)

    def kernel_loop(self) -> tuple[np.ndarray, np.ndarray]:
        """The loops' state and constants (:mod:`dsp_kernels.drive_loop`) for a compiled caller that runs whole
        control periods itself (the instrument's :func:`dsp_kernels.instrument.meter_block`, which takes the
        drive's own period steps): it advances them and :attr:`fit_sums` in place, then reports with
        :meth:`advanced`."""
        return self._loop, self._gains

    def kernel_startup(self) -> tuple[int, np.ndarray, float, np.ndarray, np.ndarray]:
        """The start-up for such a caller: (startup_samples, sweep frequencies [Hz per period], sweep moment
        [N m], the record of M_act [N m] and of y_act [m] by absolute sample, which it fills)."""
        return self.startup_samples, self._sweep_f, self._sweep_moment, self._record_m, self._record_y

    def advanced(self, sample: int, last: np.ndarray) -> None:
        """After a compiled caller ran the drive up to the absolute ``sample``: the next sample; where it
        stopped at the end of the start-up, the record's fit and the loops' design; and the status of the
        last period it ended, ``last`` = [periods ended, end sample, |y_act| [m], phase error [rad], locked
        (1/0)] (as :func:`dsp_kernels.instrument.meter_block` fills it)."""
        self._sample = int(sample)
        if last[0]:
            if self._record_m.size and int(last[1]) == self.startup_samples:
                self._fit_record()
            self._status = DriveStatus(int(last[1]), self.frequency_hz, float(last[2]), float(last[3]),
                                       self.moment_n_m, bool(last[4]))

    def observe(self, segment: DriveSegment, y_act) -> None:
        """Feed the measured y_act [m] over ``segment``'s samples; updates the loops at a period end."""
        if segment.offset != self.period_offset:
            raise ValueError("segment does not start at the drive's next sample")
        y = np.asarray(y_act, dtype=float)
        if y.shape != segment.phase.shape:
            raise ValueError(f"y_act must have shape ({segment.length},), got {y.shape}")
        sn, cs = segment.sin, segment.cos
        acc = self._acc
        acc[0] += np.dot(sn, y)
        acc[1] += np.dot(cs, y)
        acc[2] += np.dot(sn, sn)
        acc[3] += np.dot(sn, cs)
        acc[4] += np.dot(cs, cs)
        self.advance(segment.length, segment.moment, y)

    def advance(self, length: int, moment=None, y_act=None) -> None:
        """Move on by ``length`` samples whose sums are in :attr:`fit_sums`; updates the loops at a period
        end. While :attr:`starting`, ``moment`` [N m] and ``y_act`` [m] over those samples are recorded
        (the start-up's record); they are not needed otherwise."""
        if self._sample < self.startup_samples:
            sl = slice(self._sample, self._sample + length)
            self._record_m[sl] = moment
            self._record_y[sl] = y_act
        self._sample += length
        if self._sample % self._period == 0:
            self._end_period()

    def _end_period(self) -> None:
        starting = bool(self.startup_samples) and self._sample <= self.startup_samples
        amplitude, error, locked = dl.period_end(self._acc, self._loop, self._gains, not starting)
        if starting:
            self._startup_step(amplitude, error)
            return
        self._status = DriveStatus(self._sample, self.frequency_hz, amplitude, error, self.moment_n_m, locked)

    def _startup_step(self, amplitude: float, error: float) -> None:
        """Next period of the sweep / ring-down; at its end, measure the plant and start the loops."""
        if dl.startup_period(self._loop, self._sample, self._period, self._sweep_f, self._sweep_moment,
                             self.startup_samples):
            self._fit_record()
        self._status = DriveStatus(self._sample, self.frequency_hz, amplitude, error, self.moment_n_m, False)
