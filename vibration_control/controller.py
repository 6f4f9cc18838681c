"""The closed-loop multi-sine controller: pre-test, level ramp, secant corrections, abort, accuracy.

The controller sees only its own drive (six coil current commands [A]) and the six leg accelerometers
[m/s^2], from which it forms the casing accelerations at the meter origin with the static matrix R of
Eq. 30 (``casing = R legs``; the lab's sensor geometry, passed in). It never uses a platform model.

Timeline (all sample indices fixed in advance, so the drive does not depend on how the accelerometer
samples arrive):

1. pre-test (:mod:`vibration_control.pretest`): H(f) from drive to casing at coarse lines, interpolated
   to the run's lines, with its least-squares covariance and the casing noise floor; then ``quiet_s`` of
   silence;
2. *updates*: the drive spectrum ``D = H^-1 T`` (per line, 6x6) is switched in at a change point c. The
   platform settles for ``settle_s``; then one whole period ``[c + settle, c + settle + N)`` is measured:
   its DFT gives the casing line amplitudes Y exactly in steady state (no window, no leakage). Per line
   a secant (Broyden) update ``H <- H + (Y - H D) D^H / (D^H D)`` makes H reproduce the measured pair.
   It runs as recursive least squares (forgetting factor lambda) started from the pre-test's own
   covariance, so each measurement is weighted by its signal-to-noise ratio against the pre-test's and
   repeated drives in one direction average the noise instead of chasing it. The next drive
   ``D = H^-1 T`` takes effect ``lead_s`` after the period's last sample: the fixed lead by which the
   drive stream runs ahead of the accelerometers, so transport latency never matters. One update costs
   settle + N + lead samples;
3. the level ramp (``ramp_db``, ``updates_per_level`` updates each), then ``control_updates`` updates
   at the full level;
4. the program's realisations: at each realisation start the drive switches to ``H^-1 T_r``; in its
   transient periods updates continue while a whole one still fits, then the drive is frozen for the
   measured periods (periodic data for the estimator). Every measured period is still monitored.

Abort: after every measured period the per-direction 1/6-octave band levels of Y are compared with the
target of the current level (abort band ``abort_db``; only bands whose target lies ``min_snr_db`` above
the noise floor the pre-test measured, and each side of the band only where it lies
``abort_noise_sigmas`` standard deviations of the period's own noise scatter away) and the window's RMS with ``rms_limit``; a crossing raises
:class:`ControlAbort` at once, naming the direction and the band (also during the pre-test, for the RMS
limit). After an abort no more drive is released. The drive after the last sample of the program is not
produced (the release of what is in flight is the node's business).

Why per-line secant updates rather than re-identifying H: after the pre-test only one drive vector per
line is applied at a time, so H cannot be re-estimated; the rank-one secant update corrects H in the
direction that is driven (what matters for the next drive), and across the orthogonal realisations of a
broadband run the driven directions span all six, so H converges everywhere. A plain secant step takes
each period's accelerometer noise fully into H: on Table 2's lowest level (1-550 Hz every 1/19 Hz, 24 kHz)
that drive error alone was about 0.6 dB RMS per line; weighted against the pre-test it is negligible,
and what remains is the noise of the measured periods themselves (``ControlAccuracy.noise_rms_db``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import fft

from paramdoc import documented, param, table
from vibration_control.bands import Bands
from vibration_control.periodic import periodic_copy
from vibration_control.pretest import N_CHANNELS, Pretest, PretestParams, PretestResult
from vibration_control.program import MultisineProgram
from vibration_control.random_params import RandomControllerParams
from vibration_control.spec import DIRECTIONS


class ControlAbort(RuntimeError):
    """The run left an abort limit; the message names the direction and the band."""


@documented
@dataclass(frozen=True)
class ControllerParams:
    """Settings of the closed-loop controller (the same for every platform and run): the multi-sine mode's,
    the pre-test both modes share, and the random mode's (``random``)."""

    pretest: PretestParams = table(PretestParams, "The low-level pre-test (both modes).")
    lead_s: float = param(
        0.25, "s", "Lead of the drive stream over the accelerometer stream: a new drive takes effect this long "
        "after the last sample it depends on (covers the transport and the platform's block size).",
    )
    settle_s: float = param(
        1.0, "s", "Wait after a drive change before a period is measured (the shaker's transient: a 20 Hz mode "
        "with 3 % damping decays by e^-1 in 0.27 s, so 1 s leaves 2.5 % of the change).",
    )
    quiet_s: float = param(
        3.0, "s", "Silence between the pre-test and the run's first drive: the pre-test's resonant response "
        "rings down (by e^-11 with the 0.27 s decay above) before a first ramp level that may lie 50 dB below "
        "the pre-test's is measured.",
    )
    ramp_db: tuple = param(
        [-12.0, -6.0], "dB", "Levels of the ramp below the full level, in order (then the full level).",
    )
    updates_per_level: int = param(1, "-", "Corrections at each ramp level.")
    control_updates: int = param(2, "-", "Corrections at the full level before the program's realisations start.")
    forgetting: float = param(
        0.9, "-", "Forgetting factor lambda of the recursive least squares, in (0, 1]: measurements older by "
        "m updates weigh lambda^m (a memory of about 1 / (1 - lambda) = 10 updates), so the estimate still "
        "follows a slowly changing shaker while it averages the accelerometer noise.",
    )
    min_snr_db: float = param(
        10.0, "dB", "A 1/6-octave band is checked against the abort band only where its target at the current "
        "level lies at least this far above the noise floor measured in the pre-test: below, the DAQ's "
        "noise, not the shaker, sets the band's level (10 dB: the noise adds 0.4 dB, and even a two-line "
        "band stays within +2 dB with probability 0.999), e.g. on the first ramp level of a test near the "
        "noise floor.",
    )
    abort_noise_sigmas: float = param(
        5.0, "-", "Each side of a band's abort band is checked only where it lies at least this many standard "
        "deviations of the measurement's own noise scatter away (:func:`abort_sides`): a period's line "
        "amplitude is S + N, and the band's power sum |S + N|^2 scatters by sqrt(sum (2 |S|^2 E|N|^2 + "
        "E|N|^2^2)) around sum |S|^2 (the pre-test's noise floor, the target at the current level). A "
        "one-line band 10 dB above the noise scatters by 46 % in power, so -6 dB (-75 %) is 1.6 sigma "
        "away, and noise alone crossed it in one of six 1-minute runs near the noise floor; 5 sigma "
        "(one-sided 3e-7 per check) needs 19.5 dB for one line, 9.7 dB per line for ten. The upper side "
        "(+6 dB: +298 %) is checked from 7.9 dB for one line, so an over-test is caught where an "
        "under-test cannot be told from noise.",
    )
    random: RandomControllerParams = table(
        RandomControllerParams, "The random mode (a target spectral density matrix of casing accelerations; "
        "vibration_control.random_control); its pre-test is the one above.",
    )

    def __post_init__(self) -> None:
        if not isinstance(self.pretest, PretestParams):
            raise ValueError(f"pretest must be a PretestParams, got {type(self.pretest).__name__}")
        if not isinstance(self.random, RandomControllerParams):
            raise ValueError(f"random must be a RandomControllerParams, got {type(self.random).__name__}")
        for name in ("lead_s", "settle_s", "quiet_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a non-negative number, got {v!r}")
        try:
            ramp = tuple(float(v) for v in self.ramp_db)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"ramp_db must be a list of numbers, got {self.ramp_db!r}") from exc
        if any(not np.isfinite(v) or v >= 0 for v in ramp):
            raise ValueError(f"ramp_db levels must be finite and below 0 dB, got {list(ramp)}")
        object.__setattr__(self, "ramp_db", ramp)
        for name, low in (("updates_per_level", 1), ("control_updates", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        v = self.forgetting
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v <= 1:
            raise ValueError(f"forgetting must be in (0, 1], got {v!r}")
        v = self.min_snr_db
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
            raise ValueError(f"min_snr_db must be a finite number, got {v!r}")
        v = self.abort_noise_sigmas
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v < 0:
            raise ValueError(f"abort_noise_sigmas must be a non-negative number, got {v!r}")


def abort_sides(target: np.ndarray, cross: np.ndarray, noise_sq: np.ndarray, abort_db, sigmas: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Which sides of the abort band a band's measured power can be checked against, given its noise scatter.

    A period's band power is P = sum_j |S_j + N_j|^2 over the band's lines, with E|N_j|^2 = n_j (circular
    Gaussian): E P = sum |S_j|^2 + sum n_j and Var P = sum (2 |S_j|^2 n_j + n_j^2). A side is checked
    where it lies ``sigmas`` standard deviations (relative to the target sum T = sum |S_j|^2) away:
    lower if sigmas * std / T <= 1 - 10^(-abort/10), upper if <= 10^(abort/10) - 1.

    Parameters
    ----------
    target : array
        T = sum |S_j|^2 per band, at the current level [(m/s^2)^2].
    cross : array
        sum 2 |S_j|^2 n_j per band, at the current level [(m/s^2)^4].
    noise_sq : array
        sum n_j^2 per band [(m/s^2)^4].
    abort_db : float or array
        Half-width of the abort band [dB] (broadcast against the bands).
    sigmas : float
        Required distance in standard deviations [-].

    Returns
    -------
    (lower, upper) : bool arrays
        Where the lower and the upper side are checked (False where T = 0).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = sigmas * np.sqrt(cross + noise_sq) / target
        rel = np.where(target > 0, rel, np.inf)
    a = np.asarray(abort_db, dtype=float)
    return rel <= 1.0 - 10.0 ** (-a / 10.0), rel <= 10.0 ** (a / 10.0) - 1.0


def checked_legs(legs: np.ndarray, open_samples: int) -> np.ndarray:
    """The leg accelerometer samples ``legs`` (6, n) [m/s^2] as floats, after the checks either mode's
    ``observe`` makes: the shape, finite values, and no more samples than the ``open_samples`` drive
    samples released and not yet observed (ValueError naming which)."""
    x = np.asarray(legs, dtype=float)
    if x.ndim != 2 or x.shape[0] != N_CHANNELS:
        raise ValueError(f"legs must have shape (6, n), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("legs contain NaN or inf")
    if x.shape[1] > open_samples:
        raise ValueError(f"observe got {x.shape[1]} samples but only {open_samples} "
                         f"drive samples were released and not yet observed")
    return x


class LegObserver:
    """What both modes do with the accelerometer samples: check them, reconstruct the casing accelerations
    (R, Eq. 30), and feed them up to each next event of the run's schedule, so that every event sees the
    same samples whatever the block split. A subclass sets ``_r``, ``_released``, ``_observed`` and
    ``aborted`` and provides ``_next_event()``, ``_feed(pos, casing)`` and ``_handle_events()``."""

    _r: np.ndarray
    _released: int
    _observed: int
    _lead: int
    n_total: int
    aborted: ControlAbort | None

    @property
    def drive_known_until(self) -> int:
        """The first drive sample not yet determined [samples] (``n_total`` once the whole drive is): the
        start of the next drive change, which waits for the samples up to :attr:`next_unlock`."""
        raise NotImplementedError

    @property
    def next_unlock(self) -> int | None:
        """How many accelerometer samples must have been observed before more drive is determined
        [samples], or None once the whole drive is (or after an abort)."""
        raise NotImplementedError

    def _release_stop(self, ahead: int) -> int:
        """Where the next release ends: ``lead`` past the observed samples, and up to ``ahead`` [samples]
        past them where the drive is already determined (it does not depend on anything not yet
        observed, so releasing it early changes no sample of it)."""
        if isinstance(ahead, bool) or not isinstance(ahead, (int, np.integer)) or ahead < 0:
            raise ValueError(f"ahead must be a non-negative whole number of samples, got {ahead!r}")
        return min(self.n_total, self.drive_known_until, self._observed + max(self._lead, int(ahead)))

    def observe(self, legs: np.ndarray) -> None:
        """The next leg accelerometer samples (6, n) [m/s^2], any n >= 0; raises :class:`ControlAbort`
        (again on every call after an abort)."""
        if self.aborted is not None:
            raise ControlAbort(str(self.aborted))
        x = checked_legs(legs, self._released - self._observed)
        try:
            casing = self._r @ x
            i = 0
            while i < casing.shape[1]:
                pos = self._observed
                step = min(casing.shape[1] - i, self._next_event() - pos)
                self._feed(pos, casing[:, i:i + step])
                i += step
                self._observed = pos + step
                self._handle_events()
        except ControlAbort as exc:
            self.aborted = exc
            raise

    def _next_event(self) -> int:
        raise NotImplementedError

    def _feed(self, pos: int, casing: np.ndarray) -> None:
        raise NotImplementedError

    def _handle_events(self) -> None:
        raise NotImplementedError


@dataclass(frozen=True)
class Schedule:
    """Where a run's segments begin [samples from the run's first drive sample].

    ``pretest`` .. ``ramp``: pre-test; ``ramp`` .. ``control``: level ramp; ``control`` .. ``measurement``:
    corrections at full level; ``measurement`` .. ``end``: the program's realisations, each
    ``transient_periods`` + ``measured_periods`` periods of ``period_samples`` (Table 2: measured periods
    only, starting after the settling time).
    """

    pretest: int
    ramp: int
    control: int
    measurement: int
    end: int
    period_samples: int
    n_realisations: int
    transient_periods: int
    measured_periods: int

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ControlAccuracy:
    """Control accuracy measured over the program's measured periods (from the signals only).

    Attributes
    ----------
    directions : tuple of str
        Direction names.
    rms_error_db : ndarray, shape (6,)
        RMS over the lines in the control band of ``10 log10(measured / target)`` line power [dB].
    worst_band_db : ndarray, shape (6,)
        The 1/6-octave band error of largest magnitude, with its sign [dB].
    worst_band : tuple of str
        Its band edges, e.g. ``"25.2-28.3 Hz"``.
    tolerance_db : ndarray, shape (6,)
        The spec's tolerance per direction [dB].
    iterations : int
        Secant updates made in the run.
    pretest_s : float
        Length of the pre-test [s].
    pretest_reused : bool
        Whether the pre-test was an earlier run's (not part of this run's samples).
    measured_periods : int
        Periods averaged for this report.
    control_band_hz : tuple of float
    snr_db : ndarray, shape (6,)
        Median over the control band's lines of the target's power over the noise floor the pre-test
        measured, per measured period [dB].
    noise_rms_db : ndarray, shape (6,)
        The RMS line error the DAQ's noise alone gives over the measured periods, from that noise floor
        (``10 log10 e * sqrt(2 / (SNR P))`` per line, small-noise limit) [dB]: an ``rms_error_db`` close to
        it is the noise of the measurement itself, not a control error.
    """

    directions: tuple[str, ...]
    rms_error_db: np.ndarray
    worst_band_db: np.ndarray
    worst_band: tuple[str, ...]
    tolerance_db: np.ndarray
    iterations: int
    pretest_s: float
    pretest_reused: bool
    measured_periods: int
    control_band_hz: tuple[float, float]
    snr_db: np.ndarray
    noise_rms_db: np.ndarray

    @property
    def within_tolerance(self) -> bool:
        """Every direction's bands within its tolerance band."""
        return bool(np.all(np.abs(self.worst_band_db) <= self.tolerance_db))

    def as_dict(self) -> dict:
        return {
            "directions": {d: {"rms_error_db": float(self.rms_error_db[i]),
                               "worst_band_db": float(self.worst_band_db[i]),
                               "worst_band": self.worst_band[i],
                               "tolerance_db": float(self.tolerance_db[i]),
                               "snr_db": float(self.snr_db[i]),
                               "noise_rms_db": float(self.noise_rms_db[i])}
                           for i, d in enumerate(self.directions)},
            "iterations": self.iterations,
            "pretest_s": self.pretest_s,
            "pretest_reused": self.pretest_reused,
            "measured_periods": self.measured_periods,
            "control_band_hz": list(self.control_band_hz),
            "within_tolerance": self.within_tolerance,
        }


@dataclass(frozen=True)
class _Change:
    """The drive spectrum of realisation r at level_db takes effect at ``start``."""

    start: int
    realisation: int
    level_db: float


@dataclass(frozen=True)
class _Window:
    """A measured period ``[start, start + N)`` under change ``change``; ``update``: a secant update follows;
    ``report``: counted in the accuracy."""

    start: int
    change: int
    update: bool
    report: bool


class Controller(LegObserver):
    """Closed-loop MIMO multi-sine controller (see the module docstring).

    Parameters
    ----------
    program : MultisineProgram
        What to reach (:func:`vibration_control.table2_program`, :func:`vibration_control.broadband_program`).
    params : ControllerParams
    fs_hz : float
        Sample rate of drive and accelerometers [Hz]; must be the program grid's.
    casing_from_legs : ndarray, shape (6, 6)
        Static matrix R: casing accelerations at the meter origin from the six leg accelerometers (Eq. 30).
    pretest : PretestResult, optional
        A pre-test measured earlier on the same set-up (``Controller.pretest_result`` of a previous run):
        the run then starts with its ramp at sample 0, as a lab reuses its system identification for the
        next test levels. Its lines must cover the program's.
    """

    def __init__(self, program: MultisineProgram, params: ControllerParams, fs_hz: float,
                 casing_from_legs: np.ndarray, pretest: PretestResult | None = None) -> None:
        if not isinstance(program, MultisineProgram):
            raise ValueError(f"program must be a MultisineProgram, got {type(program).__name__}")
        if not np.isclose(fs_hz, program.grid.fs_hz, rtol=1e-12, atol=0):
            raise ValueError(f"fs_hz ({fs_hz}) differs from the program grid's ({program.grid.fs_hz})")
        r = np.asarray(casing_from_legs, dtype=float)
        if r.shape != (N_CHANNELS, N_CHANNELS) or not np.all(np.isfinite(r)):
            raise ValueError(f"casing_from_legs must be a finite 6x6 matrix, got shape {r.shape}")
        self.program, self.params, self.fs_hz, self._r = program, params, float(fs_hz), r
        grid = program.grid
        self._n = grid.period_samples
        self._bins = grid.bins
        self._lead = int(round(params.lead_s * fs_hz))
        self._settle = int(round(params.settle_s * fs_hz))
        if pretest is None:
            self._pre = Pretest(params.pretest, fs_hz, float(grid.f_hz[0]), float(grid.f_hz[-1]))
            self._n_pre, self._n_pre_period = self._pre.n_samples, self._pre.period_samples
        else:
            if not isinstance(pretest, PretestResult):
                raise ValueError(f"pretest must be a PretestResult, got {type(pretest).__name__}")
            if pretest.f_hz[0] > grid.f_hz[0] + 1e-9 or pretest.f_hz[-1] < grid.f_hz[-1] - 1e-9:
                raise ValueError(f"the given pre-test's lines {pretest.f_hz[0]:g}-{pretest.f_hz[-1]:g} Hz do not "
                                 f"cover the program's {grid.f_hz[0]:g}-{grid.f_hz[-1]:g} Hz")
            self._pre, self._n_pre, self._n_pre_period = None, 0, 1
        spec = program.spec
        self._bands = Bands.on_lines(grid.f_hz, grid.f_hz[0], grid.f_hz[-1])
        self._acc_bands = Bands.on_lines(grid.f_hz, *spec.control_band_hz)
        self._in_band = (grid.f_hz >= spec.control_band_hz[0]) & (grid.f_hz <= spec.control_band_hz[1])
        self._abort_db = np.array([d.abort_db for d in spec.directions])
        self._rms_limit = np.array([d.rms_limit if d.rms_limit > 0 else np.inf for d in spec.directions])
        self._build_timeline()
        # run state: only the current period's buffer, the per-line H and drive, and two waveforms
        self._observed = 0
        self._released = 0
        self._H: np.ndarray | None = None  # (n_lines, 6, 6)
        self._P: np.ndarray | None = None  # (n_lines, 6, 6): the least-squares covariance in drive space
        self._drives: dict[int, np.ndarray] = {}  # change index -> drive line spectrum (n_lines, 6)
        self._waves: dict[int, np.ndarray] = {}  # change index -> one period of drive (6, N)
        self._win_i = 0
        self._buf = np.empty((N_CHANNELS, self._n))
        self._pre_sq = np.zeros(N_CHANNELS)
        self._pre_period = 0
        self._acc_meas = np.zeros((N_CHANNELS, grid.bins.size))
        self._acc_target = np.zeros((N_CHANNELS, grid.bins.size))
        self._acc_periods = 0
        self.iterations = 0
        self.aborted: ControlAbort | None = None  # the abort that stopped the run, if any
        self.pretest_result = pretest
        self._pretest_reused = pretest is not None
        self._noise_power = None  # (6, n_lines): expected noise power per line of one measured period
        if pretest is not None:
            self._start_from(pretest)
            self._handle_events()  # the drive of the run's first change, due at sample 0

    # ------------------------------------------------------------------ timeline
    def _build_timeline(self) -> None:
        """Change points and measured windows of the whole run, fixed before it starts."""
        p, n, lead, settle = self.params, self._n, self._lead, self._settle
        prog = self.program
        changes: list[_Change] = []
        windows: list[_Window] = []
        # a quiet gap after the pre-test: its resonant response rings down before the run's first drive
        t = self._n_pre + max(lead, int(round(p.quiet_s * self.fs_hz))) if self._n_pre else 0
        ramp_start = t
        levels = [(db, p.updates_per_level) for db in p.ramp_db] + [(0.0, p.control_updates)]
        control_start = None
        for db, count in levels:
            if db == 0.0:
                control_start = t
            for _ in range(count):
                changes.append(_Change(t, 0, db))
                windows.append(_Window(t + settle, len(changes) - 1, True, False))
                t += settle + n + lead
        measurement = t
        tr = prog.transient_periods * n
        if prog.transient_periods and tr < settle:
            raise ValueError(f"transient_periods * period ({tr} samples) is shorter than settle_s "
                             f"({settle} samples): the measured periods would not be settled")
        for r in range(prog.n_realisations):
            s_r = t
            changes.append(_Change(s_r, r, 0.0))
            c = s_r
            while tr and c + settle + n + lead + settle <= s_r + tr:
                windows.append(_Window(c + settle, len(changes) - 1, True, False))
                c += settle + n + lead
                changes.append(_Change(c, r, 0.0))
            first = s_r + (tr if prog.transient_periods else settle)
            if r == 0 and not prog.transient_periods:
                measurement = first
            for q in range(prog.measured_periods):
                windows.append(_Window(first + q * n, len(changes) - 1, False, True))
            t = first + prog.measured_periods * n
        self.n_total = t
        self._changes, self._windows = changes, windows
        self._bounds = np.array([c.start for c in changes] + [t])
        self.schedule = Schedule(
            pretest=0, ramp=ramp_start, control=control_start, measurement=measurement, end=t,
            period_samples=n, n_realisations=prog.n_realisations,
            transient_periods=prog.transient_periods, measured_periods=prog.measured_periods,
        )
        # the drive of change k is computed once every sample up to its start - lead has been observed
        self._due = [max(c.start - lead, self._n_pre) for c in changes]
        self._next_change = 0

    # ------------------------------------------------------------------ drive
    @property
    def drive_known_until(self) -> int:
        if self._next_change < len(self._changes):
            return int(self._changes[self._next_change].start)
        return self.n_total

    @property
    def next_unlock(self) -> int | None:
        if self.aborted is not None or self._next_change >= len(self._changes):
            return None
        return int(self._due[self._next_change])

    def drive_ready(self, ahead: int = 0) -> np.ndarray:
        """The next drive samples (6, m) [A], in order; m may be 0.

        Every sample up to ``lead_s`` past the accelerometer samples observed, and further, up to ``ahead``
        samples past them, where the drive is already determined (:attr:`drive_known_until`: within a
        change's frozen periods; the release of the drive a lab controller has in its output buffer).
        Concatenated over all calls this is the drive signal, the same whatever ``ahead`` and whatever the
        block sizes given to :meth:`observe`. After an abort nothing more is released.
        """
        if self.aborted is not None:
            return np.zeros((N_CHANNELS, 0))
        stop = self._release_stop(ahead)
        start = self._released
        if stop <= start:
            return np.zeros((N_CHANNELS, 0))
        out = np.empty((N_CHANNELS, stop - start))
        first = self._changes[0].start
        n_pre = self._n_pre
        if start < n_pre:
            m = min(stop, n_pre) - start
            out[:, :m] = self._pre.drive(start, m)
        if stop > n_pre and start < first:
            out[:, max(start, n_pre) - start:min(stop, first) - start] = 0.0
        s = max(start, first)
        while s < stop:
            k = int(np.searchsorted(self._bounds, s, side="right")) - 1
            e = min(stop, int(self._bounds[k + 1]))
            periodic_copy(self._waves[k], s, out[:, s - start:e - start])
            s = e
        self._released = stop
        for k in [k for k in self._waves if self._bounds[k + 1] <= stop]:
            del self._waves[k]  # (its drive spectrum stays until its windows are measured)
        return out

    def _compute_change(self, k: int) -> None:
        """Drive spectrum and one period of waveform for change k from the current H."""
        c = self._changes[k]
        target = self.program.targets[c.realisation] * 10.0 ** (c.level_db / 20.0)  # (6, n_lines)
        try:
            d = np.linalg.solve(self._H, target.T[:, :, None])[:, :, 0]  # (n_lines, 6)
        except np.linalg.LinAlgError as exc:
            raise ControlAbort("controller: abort: the drive-to-casing FRF became singular") from exc
        spec = np.zeros((N_CHANNELS, self._n // 2 + 1), dtype=complex)
        spec[:, self._bins] = d.T * (self._n / 2.0)  # peak amplitude c = 2 X, X = rfft / N
        self._drives[k] = d
        self._waves[k] = fft.irfft(spec, n=self._n, axis=-1)

    # ------------------------------------------------------------------ measurement
    def _next_event(self) -> int:
        ev = [self.n_total]
        if self._pre_period < self._pre_periods_total:
            ev.append((self._pre_period + 1) * self._n_pre_period)
        if self._win_i < len(self._windows):
            w = self._windows[self._win_i]
            ev.append(w.start + self._n if self._observed >= w.start else w.start)
        if self._next_change < len(self._changes):
            ev.append(self._due[self._next_change])
        return max(min(ev), self._observed + 1)

    @property
    def samples_observed(self) -> int:
        """Accelerometer samples observed so far."""
        return self._observed

    @property
    def _pre_periods_total(self) -> int:
        return self._n_pre // self._n_pre_period

    def _feed(self, pos: int, casing: np.ndarray) -> None:
        n = casing.shape[1]
        if pos < self._n_pre:
            self._pre.process(pos, casing)
            m = min(n, self._n_pre - pos)
            self._pre_sq += np.sum(casing[:, :m] ** 2, axis=1)
        if self._win_i < len(self._windows):
            w = self._windows[self._win_i]
            a, b = max(pos, w.start), min(pos + n, w.start + self._n)
            if a < b:
                self._buf[:, a - w.start:b - w.start] = casing[:, a - pos:b - pos]

    def _handle_events(self) -> None:
        pos = self._observed
        n_pre = self._n_pre_period
        while self._pre_period < self._pre_periods_total and pos >= (self._pre_period + 1) * n_pre:
            rms = np.sqrt(self._pre_sq / n_pre)
            self._pre_sq[:] = 0.0
            self._pre_period += 1
            self._check_rms(rms, "the pre-test")
            if self._pre_period == self._pre_periods_total:
                self.pretest_result = self._pre.result()
                self._start_from(self.pretest_result)
        while self._win_i < len(self._windows) and pos >= self._windows[self._win_i].start + self._n:
            self._end_window(self._windows[self._win_i])
            self._win_i += 1
        while self._next_change < len(self._changes) and pos >= self._due[self._next_change]:
            self._compute_change(self._next_change)
            self._next_change += 1

    def _start_from(self, pre: PretestResult) -> None:
        """H, its least-squares covariance and the noise floor at the run's lines, from the pre-test."""
        grid = self.program.grid
        self._H = pre.at(grid.f_hz)
        info = pre.information(grid.f_hz, grid.period_s)
        self._P = (1.0 / info)[:, None, None] * np.eye(N_CHANNELS)[None]
        self._noise_power = 2.0 * pre.noise_psd(grid.f_hz) * grid.df_hz
        band_noise = self._bands.sums(self._noise_power)
        band_target = self._bands.sums(self.program.target_power)
        with np.errstate(divide="ignore"):
            self._band_snr_db = 10.0 * np.log10(band_target / band_noise)  # at full level
        # The band power's noise variance at the level lam (target lam T): lam sum 2 T N + sum N^2.
        self._band_target = band_target
        self._band_cross = self._bands.sums(2.0 * self.program.target_power * self._noise_power)
        self._band_noise_sq = self._bands.sums(self._noise_power**2)

    def _checked_sides(self, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """:func:`abort_sides` of every band at the level ``lam`` (power ratio)."""
        return abort_sides(lam * self._band_target, lam * self._band_cross, self._band_noise_sq,
                           self._abort_db[:, None], self.params.abort_noise_sigmas)

    def _end_window(self, w: _Window) -> None:
        """Measure the period just completed, check the abort limits, update H, accumulate the accuracy."""
        n = self._n
        y = fft.rfft(self._buf, axis=-1)[:, self._bins] * (2.0 / n)
        y *= np.exp(-2j * np.pi * self._bins * (w.start % n) / n)  # phase referred to sample 0 (mod N)
        c = self._changes[w.change]
        power = np.abs(y) ** 2
        target_power = self.program.target_power * 10.0 ** (c.level_db / 10.0)
        self._check_rms(np.sqrt(np.mean(self._buf**2, axis=1)), f"at {c.level_db:+.0f} dB")
        err = self._bands.error_db(power, target_power)  # (6, n_bands)
        checked = self._band_snr_db + c.level_db >= self.params.min_snr_db
        low, high = self._checked_sides(10.0 ** (c.level_db / 10.0))
        err0 = np.nan_to_num(err, nan=0.0)
        bad = checked & ((low & (err0 < -self._abort_db[:, None])) | (high & (err0 > self._abort_db[:, None])))
        if bad.any():
            i, b = np.argwhere(bad)[0]
            raise ControlAbort(
                f"controller: abort: {DIRECTIONS[i]}, 1/6-octave band {self._bands.label(b)} at "
                f"{err[i, b]:+.1f} dB, beyond the +-{self._abort_db[i]:.1f} dB abort limit "
                f"(level {c.level_db:+.0f} dB, sample {w.start + n})")
        if w.report:
            self._acc_meas += power
            self._acc_target += target_power
            self._acc_periods += 1
        if w.update:
            self._secant_update(self._drives[w.change], y.T)
        for k in [k for k in self._drives if k < w.change]:
            del self._drives[k]

    def _secant_update(self, d: np.ndarray, y: np.ndarray) -> None:
        """Per line the recursive-least-squares step for drive d and response y (n_lines, 6).

        ``K = P D / (lambda + D^H P D)``, ``H <- H + (Y - H D) K^H``, ``P <- (P - K D^H P) / lambda``, P in
        units of one measured period's noise, starting from the pre-test's covariance
        (:meth:`PretestResult.information`). With ``D^H P D >> lambda`` (a drive far above the pre-test's
        level, or a new direction) this is the secant (Broyden) step ``H <- H + (Y - H D) D^H / (D^H D)``;
        a drive near the noise floor changes H little, and repeated drives along one direction are
        averaged with weights |D|^2 (their signal-to-noise ratio).
        """
        lam = self.params.forgetting
        pd = np.einsum("kij,kj->ki", self._P, d)  # P D
        den = lam + np.einsum("ki,ki->k", np.conj(d), pd).real
        gain = pd / den[:, None]  # K
        resid = y - np.einsum("koi,ki->ko", self._H, d)
        self._H = self._H + resid[:, :, None] * np.conj(gain)[:, None, :]
        dp = np.einsum("ki,kij->kj", np.conj(d), self._P)  # D^H P
        self._P = (self._P - gain[:, :, None] * dp[:, None, :]) / lam
        self.iterations += 1

    def _check_rms(self, rms: np.ndarray, when: str) -> None:
        over = rms > self._rms_limit
        if over.any():
            i = int(np.argmax(over))
            raise ControlAbort(f"controller: abort: {DIRECTIONS[i]}, RMS {rms[i]:.4g} beyond the "
                               f"{self._rms_limit[i]:.4g} RMS limit ({when})")

    # ------------------------------------------------------------------ report
    def accuracy(self) -> ControlAccuracy | None:
        """The control accuracy over the measured periods seen so far (None before the first)."""
        if self._acc_periods == 0:
            return None
        sel = self._in_band & np.all(self._acc_target > 0, axis=0)
        with np.errstate(divide="ignore"):
            line_db = 10.0 * np.log10(self._acc_meas[:, sel] / self._acc_target[:, sel])
        rms = np.sqrt(np.mean(line_db**2, axis=1))
        band = self._acc_bands.error_db(self._acc_meas, self._acc_target)
        worst = np.nanargmax(np.abs(band), axis=1)
        snr = self.program.target_power[:, sel] / self._noise_power[:, sel]  # per line and measured period
        spec = self.program.spec
        return ControlAccuracy(
            directions=DIRECTIONS,
            rms_error_db=rms,
            worst_band_db=band[np.arange(N_CHANNELS), worst],
            worst_band=tuple(self._acc_bands.label(b) for b in worst),
            tolerance_db=np.array([d.tolerance_db for d in spec.directions]),
            iterations=self.iterations,
            pretest_s=self.pretest_result.duration_s,
            pretest_reused=self._pretest_reused,
            measured_periods=self._acc_periods,
            control_band_hz=spec.control_band_hz,
            snr_db=np.median(10.0 * np.log10(snr), axis=1),
            noise_rms_db=np.sqrt(np.mean(2.0 / (snr * self._acc_periods), axis=1)) * 10.0 / np.log(10.0),
        )

    def accuracy_dict(self) -> Mapping | None:
        """:meth:`accuracy` as plain data (for a node's status or a report)."""
        acc = self.accuracy()
        return None if acc is None else acc.as_dict()
