"""The closed-loop MIMO random controller: pre-test, drive SDM, time-domain randomisation, corrections.

The random-target mode of issue 9 Section 2, as a commercial MIMO random controller runs it (Underwood's
MIMO random control; Sandia's Rattlesnake "random vibration" environment): the target is a 6x6 spectral
density matrix ``S_T(f)`` of the casing accelerations at the meter origin
(:mod:`vibration_control.random_target`), reached from the controller's own drive and the six leg
accelerometers (casing accelerations by the static matrix R of Eq. 30). It never uses a platform model.

Timeline (all sample indices fixed in advance; the drive never depends on how the accelerometer samples
arrive):

1. the pre-test of the multi-sine mode (:mod:`vibration_control.pretest`): H(f) from drive to casing,
   interpolated to the drive lines ``k / T_f`` of the controller's frame (``frame_s``), and the casing
   noise floor; then ``quiet_s`` of silence;
2. the drive: ``S_D = Z (lambda A) Z^H`` with ``Z = H^-1``, ``lambda`` the current level (``ramp_db``,
   then 0 dB) and ``A`` the *requested* response SDM, ``A = S_T`` at first. ``S_D`` is factorised and
   played as overlap-added half-sine-windowed random frames, one every ``T_f / 2``
   (:mod:`vibration_control.randomisation`); a new ``S_D`` takes effect at a frame boundary;
3. *updates*: once the last frame of the previous ``S_D`` has ended and ``settle_s`` more have passed,
   the response SDM ``S_Y`` is estimated over ``averages_per_update`` Welch segments (``segment_s``,
   Hann, 50 % overlap: :class:`estimator.welch.WelchEstimator`) at the control lines ``k / T_e``, and the
   request A (held at the control lines, interpolated to the drive lines) is corrected per line,
   with ``Y = S_Y / lambda``: the PSDs by their ratio, the normalised cross-spectra
   ``rho_ij = S_ij / sqrt(S_ii S_jj)`` by their difference,

       A_ii <- A_ii (S_T,ii / Y_ii)^g,   rho_A,ij <- rho_A,ij + g (rho_T,ij - rho_Y,ij),

   the matrix of ``rho_A`` made positive semi-definite again (nearest such matrix, rescaled to a unit
   diagonal, so that the coherences' scatter never moves the PSDs). The gain is
   ``g_n = max(1 / (n + 1), 1 / memory_updates)`` at the n-th update: the first update takes the full
   step, the next ones average the estimates' scatter, as a stochastic approximation does. The next
   ``S_D`` starts with the first frame that begins ``lead_s`` after the estimate's last sample, so
   transport latency never matters. ``updates_per_level`` updates at each ramp level, then
   ``control_updates`` at the full level;
4. the measured segment: the drive SDM frozen, ``RandomProgram.measured_s`` (whole segment hops)
   estimated for the accuracy report, and monitored in windows of ``averages_per_update`` segments (the
   last one up to twice as long: it takes the remainder).

Abort: at the end of every estimate (update or monitor window) the per-direction 1/6-octave band levels
of ``diag S_Y`` are compared with the target of the current level (abort band ``abort_db``, only bands
whose target lies ``min_snr_db`` above the pre-test's noise floor), and the window's RMS with
``rms_limit`` (also every pre-test period). A crossing raises
:class:`vibration_control.controller.ControlAbort` at once, naming the direction and the band of the
worst crossing; no more drive is released.

Why a ratio for the PSDs: the additive correction ``A + g (S_T - Y)`` is its first-order form, but a
single estimate a few dB high (a line's estimate from 20 averages scatters by 1 dB) drives it to zero
or below, where a ratio only scales. Why correct ``A`` rather than re-identify H: the pre-test's H is
good to a few 0.1 % (it is the multi-sine mode's); what the inverse cannot foresee is systematic, chiefly
the frames' window smoothing the drive's sharp notches at the shaker's suspension modes, which also
mixes the directions there (with 2 s frames a 0.9 coherence came out 0.8 at the modes). Correcting the
requested response with the measured error removes what remains whatever its cause, without a model of
it. Why drive frames longer than the Welch segments: the drive SDM has the shaker's sharp features, the
response SDM only the target's smooth ones; 8 s frames smooth the former 16 times less than 2 s ones,
and 2 s segments give four times the averages of 8 s ones in the same time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from estimator.welch import WelchEstimator, WelchParams
from vibration_control.bands import Bands
from vibration_control.controller import ControlAbort, ControlAccuracy, ControllerParams, LegObserver, Schedule
from vibration_control.pretest import N_CHANNELS, Pretest, PretestResult
from vibration_control.random_target import RandomProgram
from vibration_control.randomisation import FrameRandomiser, project_psd, psd_factor
from vibration_control.spec import DIRECTIONS, LineGrid

#: Variance factor of a Welch estimate with a Hann window at 50 % overlap over independent segments
#: (Welch 1967: 1 + 2 rho^2, rho = 0.167 the window's overlap correlation).
WELCH_HANN_50_VARIANCE = 1.056


@dataclass(frozen=True)
class RandomControlAccuracy(ControlAccuracy):
    """Control accuracy of a random run over its measured segment, from the signals only.

    As :class:`vibration_control.controller.ControlAccuracy`, for the controlled directions only, with
    the control lines ``k / T_e`` and ``S_Y`` the Welch estimate over the measured segment: ``rms_error_db`` is the RMS
    over the control band's lines of ``10 log10(S_Y,ii / S_T,ii)``, ``worst_band_db`` the worst
    1/6-octave band of the band-integrated PSD. ``measured_periods`` is the number of Welch segments
    averaged (``averages``); ``noise_rms_db`` the RMS line error the estimate's own scatter gives for a
    Gaussian signal, ``10 log10(e) sqrt(1.056 / K)`` (Hann, 50 % overlap): a random controller's error
    cannot be measured much below it in that time (the random-phase frames scatter a little less: 0.52 dB
    was measured with 0.58 predicted at 24 kHz, 59 averages).

    Additional attributes
    ---------------------
    averages : int
        Welch segments averaged [-].
    pairs : tuple of str
        The pairs of controlled directions, ``"y-theta_x"``.
    coherence_target, coherence_measured : ndarray, shape (n_pairs,)
        Ordinary coherence ``|S_ij|^2 / (S_ii S_jj)``: the target's, and the measured one's mean over the
        control band's lines [-] (the estimate is biased up by about (1 - gamma^2)^2 / K).
    phase_target_deg, phase_measured_deg : ndarray, shape (n_pairs,)
        ``arg S_ij``: the target's, and the measured one (of the control band's summed normalised
        cross-spectrum; meaningless where the coherence is near 0) [deg].
    """

    averages: int = 0
    pairs: tuple[str, ...] = ()
    coherence_target: np.ndarray | None = None
    coherence_measured: np.ndarray | None = None
    phase_target_deg: np.ndarray | None = None
    phase_measured_deg: np.ndarray | None = None

    @property
    def coherence_error(self) -> float:
        """Largest ``|measured - target|`` coherence over the pairs [-] (0 with one direction)."""
        if not self.pairs:
            return 0.0
        return float(np.max(np.abs(self.coherence_measured - self.coherence_target)))

    def as_dict(self) -> dict:
        out = super().as_dict()
        out["kind"] = "random"
        out["averages"] = self.averages
        out["coherence_error"] = self.coherence_error
        out["coherence"] = {p: {"target": float(self.coherence_target[k]),
                                "measured": float(self.coherence_measured[k]),
                                "phase_target_deg": float(self.phase_target_deg[k]),
                                "phase_measured_deg": float(self.phase_measured_deg[k])}
                            for k, p in enumerate(self.pairs)}
        return out


@dataclass(frozen=True)
class _Version:
    """A drive SDM at ``level_db``, played from frame ``first_frame`` on."""

    first_frame: int
    level_db: float


@dataclass(frozen=True)
class _Window:
    """``n_avg`` Welch segments from sample ``start`` under version ``version``; ``update``: a correction
    follows; ``report``: counted in the accuracy."""

    start: int
    n_avg: int
    version: int
    update: bool
    report: bool


class _WindowState:
    """A window in progress: its Welch estimator, the sum of squares for its RMS, the samples fed."""

    def __init__(self, welch: WelchEstimator) -> None:
        self.welch = welch
        self.sumsq = np.zeros(N_CHANNELS)
        self.fed = 0


def _even_samples(name: str, seconds: float, fs_hz: float) -> int:
    n_float = seconds * fs_hz
    n = int(round(n_float))
    if abs(n - n_float) > 1e-9 * n_float or n % 2 or n < 4:
        raise ValueError(f"fs_hz * {name} = {n_float:g} must be an even whole number of samples")
    return n


class RandomController(LegObserver):
    """Closed-loop MIMO random controller (see the module docstring).

    The node interface of :class:`vibration_control.controller.Controller`: :meth:`drive_ready`,
    :meth:`observe`, ``n_total``, ``schedule`` (``period_samples`` is the frame, ``measured_periods`` the
    measured segment's Welch segments), :meth:`accuracy`, :meth:`accuracy_dict`.

    Parameters
    ----------
    program : RandomProgram
        What to reach (:func:`vibration_control.random_program`).
    params : ControllerParams
        The controller's settings: the timing, ramp and abort checks both modes share (``lead_s``,
        ``settle_s``, ``quiet_s``, ``ramp_db``, ``updates_per_level``, ``min_snr_db``), the pre-test
        (``pretest``) and this mode's own (``random``).
    fs_hz : float
        Sample rate of drive and accelerometers [Hz].
    casing_from_legs : ndarray, shape (6, 6)
        Static matrix R: casing accelerations at the meter origin from the six leg accelerometers (Eq. 30).
    pretest : PretestResult, optional
        A pre-test measured earlier on the same set-up (by either mode): the run then starts with its ramp
        at sample 0.
    """

    def __init__(self, program: RandomProgram, params: ControllerParams, fs_hz: float,
                 casing_from_legs: np.ndarray, pretest: PretestResult | None = None) -> None:
        if not isinstance(program, RandomProgram):
            raise ValueError(f"program must be a RandomProgram, got {type(program).__name__}")
        r = np.asarray(casing_from_legs, dtype=float)
        if r.shape != (N_CHANNELS, N_CHANNELS) or not np.all(np.isfinite(r)):
            raise ValueError(f"casing_from_legs must be a finite 6x6 matrix, got shape {r.shape}")
        if not isinstance(params, ControllerParams):
            raise ValueError(f"params must be a ControllerParams, got {type(params).__name__}")
        n, n_e = (_even_samples(name, getattr(params.random, name), fs_hz) for name in ("frame_s", "segment_s"))
        self.program, self.params, self.fs_hz = program, params, float(fs_hz)
        self._r = r
        self._n, self._hop = n, n // 2
        self._ne, self._hope = n_e, n_e // 2
        self.grid = LineGrid.spanning(fs_hz, fs_hz / n_e, *program.band_hz)  # the control lines
        self.drive_grid = LineGrid.spanning(fs_hz, fs_hz / n, *program.band_hz)
        f = self.grid.f_hz
        f_d = self.drive_grid.f_hz
        self._target_drive_diag = np.einsum("kii->ki", program.target_sdm(f_d)).real  # (n_drive, 6)
        self._target = program.target_sdm(f)  # (n_lines, 6, 6), full level
        diag = np.einsum("kii->ik", self._target).real  # (6, n_lines)
        self._target_diag = diag
        live = diag > 0
        self._mask = (live.T[:, :, None] & live.T[:, None, :])  # (n_lines, 6, 6) controlled entries
        self._lead = int(round(params.lead_s * fs_hz))
        self._settle = int(round(params.settle_s * fs_hz))
        if pretest is None:
            self._pre = Pretest(params.pretest, fs_hz, float(min(f[0], f_d[0])), float(max(f[-1], f_d[-1])))
            self._n_pre, self._n_pre_period = self._pre.n_samples, self._pre.period_samples
        else:
            if not isinstance(pretest, PretestResult):
                raise ValueError(f"pretest must be a PretestResult, got {type(pretest).__name__}")
            if pretest.f_hz[0] > min(f[0], f_d[0]) + 1e-9 or pretest.f_hz[-1] < max(f[-1], f_d[-1]) - 1e-9:
                raise ValueError(f"the given pre-test's lines {pretest.f_hz[0]:g}-{pretest.f_hz[-1]:g} Hz do not "
                                 f"cover the program's {f[0]:g}-{f[-1]:g} Hz")
            self._pre, self._n_pre, self._n_pre_period = None, 0, 1
        spec = program.spec
        self._dirs = np.flatnonzero(program.mask)
        self._bands = Bands.on_lines(f, f[0], f[-1])
        self._acc_bands = Bands.on_lines(f, *spec.control_band_hz)
        self._in_band = (f >= spec.control_band_hz[0]) & (f <= spec.control_band_hz[1])
        if not np.any(self._in_band & np.all(live[self._dirs], axis=0)):
            raise ValueError("the target has no line in the control band")
        self._abort_db = np.array([d.abort_db for d in spec.directions])
        self._rms_limit = np.array([d.rms_limit if d.rms_limit > 0 else np.inf for d in spec.directions])
        self._build_timeline()
        self._rand = FrameRandomiser(n, self.drive_grid.bins, fs_hz, program.seed, self._s0)
        self._welch = WelchParams(segment_length=n_e, overlap_fraction=0.5, nfft=n_e)
        # run state
        self._observed = 0
        self._released = 0
        self._A = self._target.copy()  # the requested response SDM at full level
        self._Z: np.ndarray | None = None
        self._factors: dict[int, np.ndarray] = {}  # version -> drive SDM factor at its level
        self._versions_set = 0  # versions whose drive SDM factor has been computed
        self._frames: dict[int, np.ndarray] = {}  # frame index -> windowed frame (6, N)
        self._win_i = 0
        self._states: dict[int, _WindowState] = {}
        self._pre_sq = np.zeros(N_CHANNELS)
        self._pre_period = 0
        self._acc_sum = np.zeros_like(self._target)
        self._acc_avg = 0
        self.iterations = 0
        self.aborted: ControlAbort | None = None
        self.pretest_result = pretest
        self._pretest_reused = pretest is not None
        self._noise_psd: np.ndarray | None = None
        if pretest is not None:
            self._start_from(pretest)

    # ------------------------------------------------------------------ timeline
    def _build_timeline(self) -> None:
        p, hop, lead, settle = self.params, self._hop, self._lead, self._settle
        n_e, hop_e = self._ne, self._hope
        k_u = p.random.averages_per_update
        s0 = self._n_pre + max(lead, int(round(p.quiet_s * self.fs_hz))) if self._n_pre else 0
        versions: list[_Version] = []
        windows: list[_Window] = []
        j = 0
        control_start = None
        for db, count in [(db, p.updates_per_level) for db in p.ramp_db] + [(0.0, p.random.control_updates)]:
            if db == 0.0:
                control_start = s0 + j * hop
            for _ in range(count):
                versions.append(_Version(j, db))
                w0 = s0 + (j + 1) * hop + settle  # the previous version's last frame ends at s0 + (j + 1) hop
                windows.append(_Window(w0, k_u, len(versions) - 1, True, False))
                end = w0 + n_e + (k_u - 1) * hop_e
                j = -(-(end + lead - s0) // hop)  # first frame that starts lead after the estimate
        versions.append(_Version(j, 0.0))
        measurement = s0 + (j + 1) * hop + settle
        # (1e-6: a length given as whole segments, (n_e + (k - 1) hop_e) / fs, gives k despite rounding)
        k_m = max(1, -(-(int(np.ceil(self.program.measured_s * self.fs_hz - 1e-6)) - n_e) // hop_e) + 1)
        k = 0
        while k < k_m:  # monitoring windows of k_u segments, the last one taking the remainder (a short
            kk = k_u if k_m - k >= 2 * k_u else k_m - k  # window's scatter would cross the abort band itself)
            windows.append(_Window(measurement + k * hop_e, kk, len(versions) - 1, False, True))
            k += kk
        self.n_total = measurement + n_e + (k_m - 1) * hop_e
        self._s0, self._versions, self._windows = s0, versions, windows
        self._first_frames = np.array([v.first_frame for v in versions])
        self.schedule = Schedule(pretest=0, ramp=s0, control=control_start, measurement=measurement,
                                 end=self.n_total, period_samples=self._n, n_realisations=1, transient_periods=0,
                                 measured_periods=k_m)

    def _window_end(self, w: _Window) -> int:
        return w.start + self._ne + (w.n_avg - 1) * self._hope

    # ------------------------------------------------------------------ drive
    @property
    def drive_known_until(self) -> int:
        v = self._versions_set
        if v < len(self._versions):  # frame j covers [s0 + j hop, s0 + (j + 2) hop): before its first frame
            return int(self._s0 + self._first_frames[v] * self._hop)  # only older versions' frames sound
        return self.n_total

    @property
    def next_unlock(self) -> int | None:
        v = self._versions_set
        if self.aborted is not None or v >= len(self._versions):
            return None
        if v == 0:
            return self._n_pre  # the first drive SDM comes from the pre-test
        return next(self._window_end(w) for w in self._windows if w.update and w.version == v - 1)

    def drive_ready(self, ahead: int = 0) -> np.ndarray:
        """The next drive samples (6, m) [A], in order; m may be 0 (nothing after an abort).

        Every sample up to ``lead_s`` past the accelerometer samples observed, and further, up to ``ahead``
        samples past them, where the drive is already determined (:attr:`drive_known_until`: the frames of
        drive SDMs already computed). Concatenated over all calls this is the drive signal, the same
        whatever ``ahead`` and whatever the block sizes given to :meth:`observe`.
        """
        if self.aborted is not None:
            return np.zeros((N_CHANNELS, 0))
        stop = self._release_stop(ahead)
        start = self._released
        if stop <= start:
            return np.zeros((N_CHANNELS, 0))
        out = np.zeros((N_CHANNELS, stop - start))
        if start < self._n_pre:
            m = min(stop, self._n_pre) - start
            out[:, :m] = self._pre.drive(start, m)
        if stop > self._s0:
            for j in self._rand.frames_covering(max(start, self._s0), stop):
                self._rand.add(out, start, j, self._frame(j))
        self._released = stop
        for j in [j for j in self._frames if self._rand.frame_start(j) + self._n <= stop]:
            del self._frames[j]
        return out

    def _frame(self, j: int) -> np.ndarray:
        if j not in self._frames:
            v = int(np.searchsorted(self._first_frames, j, side="right")) - 1
            self._frames[j] = self._rand.synthesise(j, self._factors[v])
            for old in [u for u in self._factors if u < v]:  # frames are made in order: done with them
                del self._factors[old]
        return self._frames[j]

    def _set_drive(self, version: int) -> None:
        """The drive SDM factor of ``version`` from the current request A: ``sqrt(lambda) Z A^(1/2)`` at the
        drive lines, A interpolated from the control lines as PSD ratios to the target (linear) and
        normalised cross-spectra (linear: a convex combination of PSD matrices is PSD)."""
        lam = 10.0 ** (self._versions[version].level_db / 10.0)
        f, f_d = self.grid.f_hz, self.drive_grid.f_hz
        d_t = self._target_diag.T
        d_a = np.einsum("kii->ki", self._A).real
        ratio = np.where(d_t > 0, d_a / np.where(d_t > 0, d_t, 1.0), 0.0)
        sq = np.sqrt(np.where(d_a > 0, d_a, 1.0))
        rho = self._A / (sq[:, :, None] * sq[:, None, :])
        d_new = self._target_drive_diag * np.array([np.interp(f_d, f, c) for c in ratio.T]).T
        rho_d = (np.array([[np.interp(f_d, f, rho[:, i, j].real) for j in range(N_CHANNELS)]
                           for i in range(N_CHANNELS)])
                 + 1j * np.array([[np.interp(f_d, f, rho[:, i, j].imag) for j in range(N_CHANNELS)]
                                  for i in range(N_CHANNELS)]))
        s = np.sqrt(d_new)
        a_d = np.transpose(rho_d, (2, 0, 1)) * s[:, :, None] * s[:, None, :]
        self._factors[version] = np.sqrt(lam) * (self._Z @ psd_factor(a_d))
        self._versions_set = version + 1

    # ------------------------------------------------------------------ measurement
    @property
    def samples_observed(self) -> int:
        """Accelerometer samples observed so far."""
        return self._observed

    def _next_event(self) -> int:
        """The next sample index at which something completes: no feed crosses a Welch segment's end, so
        every segment is transformed alone, whatever the block sizes (bit-identical estimates)."""
        pos = self._observed
        ev = [self.n_total]
        if self._n_pre and self._pre_period < self._n_pre // self._n_pre_period:
            ev.append((self._pre_period + 1) * self._n_pre_period)
        for k in range(self._win_i, len(self._windows)):
            w = self._windows[k]
            if w.start > pos:
                ev.append(w.start)
                break
            fed = self._states[k].fed if k in self._states else 0
            done = 0 if fed < self._ne else (fed - self._ne) // self._hope + 1
            ev.append(w.start + self._ne + done * self._hope)
        return max(min(ev), pos + 1)

    def _feed(self, pos: int, casing: np.ndarray) -> None:
        n = casing.shape[1]
        if pos < self._n_pre:
            self._pre.process(pos, casing)
            m = min(n, self._n_pre - pos)
            self._pre_sq += np.sum(casing[:, :m] ** 2, axis=1)
        for k in range(self._win_i, len(self._windows)):
            w = self._windows[k]
            if w.start >= pos + n:
                break
            a, b = max(pos, w.start), min(pos + n, self._window_end(w))
            if a >= b:
                continue
            st = self._states.get(k)
            if st is None:
                st = self._states[k] = _WindowState(WelchEstimator(self._welch, self.fs_hz, DIRECTIONS))
            seg = casing[:, a - pos:b - pos]
            st.welch.process(seg)
            st.sumsq += np.sum(seg**2, axis=1)
            st.fed += b - a

    def _handle_events(self) -> None:
        pos = self._observed
        n_pre = self._n_pre_period
        while self._n_pre and self._pre_period < self._n_pre // n_pre and pos >= (self._pre_period + 1) * n_pre:
            rms = np.sqrt(self._pre_sq / n_pre)
            self._pre_sq[:] = 0.0
            self._pre_period += 1
            self._check_rms(rms, "the pre-test")
            if self._pre_period == self._n_pre // n_pre:
                self.pretest_result = self._pre.result()
                self._start_from(self.pretest_result)
        while self._win_i < len(self._windows) and pos >= self._window_end(self._windows[self._win_i]):
            self._end_window(self._win_i)
            self._win_i += 1

    def _start_from(self, pre: PretestResult) -> None:
        """Z = H^-1 at the frame's lines, the noise floor, and the first drive SDM."""
        f = self.grid.f_hz
        try:
            self._Z = np.linalg.inv(pre.at(self.drive_grid.f_hz))
        except np.linalg.LinAlgError as exc:
            raise ControlAbort("controller: abort: the drive-to-casing FRF of the pre-test is singular") from exc
        self._noise_psd = pre.noise_psd(f)  # (6, n_lines) [unit^2/Hz]
        with np.errstate(divide="ignore"):
            self._band_snr_db = 10.0 * np.log10(self._bands.sums(self._target_diag)
                                                / self._bands.sums(self._noise_psd))
        self._set_drive(0)

    def _end_window(self, k: int) -> None:
        """The estimate of window k: abort checks, then a correction or the accuracy's accumulation."""
        w = self._windows[k]
        st = self._states.pop(k)
        g = st.welch.result().g[:, :, self.grid.bins]  # G_ij = E[conj(Y_i) Y_j]
        s_y = np.transpose(g, (2, 1, 0))  # S_ij = E[Y_i conj(Y_j)] (n_lines, 6, 6)
        level = self._versions[w.version].level_db
        lam = 10.0 ** (level / 10.0)
        end = self._window_end(w)
        self._check_rms(np.sqrt(st.sumsq / (end - w.start)), f"at {level:+.0f} dB")
        power = np.einsum("kii->ik", s_y).real
        err = self._bands.error_db(power, self._target_diag * lam)  # NaN where not controlled
        checked = self._band_snr_db + level >= self.params.min_snr_db
        bad = checked & (np.abs(np.nan_to_num(err, nan=0.0)) > self._abort_db[:, None])
        if bad.any():  # name the worst crossing
            i, b = np.unravel_index(np.argmax(np.where(bad, np.abs(np.nan_to_num(err)), -1.0)), bad.shape)
            raise ControlAbort(
                f"controller: abort: {DIRECTIONS[i]}, 1/6-octave band {self._bands.label(b)} at "
                f"{err[i, b]:+.1f} dB, beyond the +-{self._abort_db[i]:.1f} dB abort limit "
                f"(level {level:+.0f} dB, sample {end})")
        if w.report:
            self._acc_sum += s_y * w.n_avg
            self._acc_avg += w.n_avg
        if w.update:
            self._correct(s_y / lam)
            self._set_drive(w.version + 1)

    def _correct(self, y: np.ndarray) -> None:
        """One correction of the request A from the full-level response estimate ``y`` (n_lines, 6, 6)."""
        gain = max(1.0 / (self.iterations + 1), 1.0 / self.params.random.memory_updates)
        live = self._mask
        d_t = self._target_diag.T  # (n_lines, 6)
        d_y = np.einsum("kii->ki", y).real
        d_a = np.einsum("kii->ki", self._A).real
        ok = (d_t > 0) & (d_y > 0) & (d_a > 0)
        ratio = np.where(ok, d_t / np.where(ok, d_y, 1.0), 1.0)
        d_new = np.where(ok, d_a * ratio**gain, d_a)
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = [np.where(live, m / np.sqrt(dm[:, :, None] * dm[:, None, :]), 0.0)
                   for m, dm in ((self._A, d_a), (y, d_y), (self._target, d_t))]
        rho_a = np.nan_to_num(rho[0] + gain * (rho[2] - rho[1]))
        idx = np.arange(N_CHANNELS)
        rho_a[:, idx, idx] = np.where(d_t > 0, 1.0, 0.0)
        # the nearest PSD matrix, back to unit diagonal (a congruence keeps it PSD): the coherence update
        # never moves the PSDs the ratio update set
        rho_a = project_psd(rho_a)
        r = np.sqrt(np.einsum("kii->ki", rho_a).real)
        r = np.where(r > 0, r, 1.0)
        sq = np.sqrt(d_new)
        self._A = rho_a * (sq / r)[:, :, None] * (sq / r)[:, None, :]
        self.iterations += 1

    def _check_rms(self, rms: np.ndarray, when: str) -> None:
        over = rms > self._rms_limit
        if over.any():
            i = int(np.argmax(over))
            raise ControlAbort(f"controller: abort: {DIRECTIONS[i]}, RMS {rms[i]:.4g} beyond the "
                               f"{self._rms_limit[i]:.4g} RMS limit ({when})")

    # ------------------------------------------------------------------ report
    def measured_sdm(self) -> np.ndarray | None:
        """The response SDM estimated over the measured segment so far (n_lines, 6, 6), None before."""
        return None if self._acc_avg == 0 else self._acc_sum / self._acc_avg

    def accuracy(self) -> RandomControlAccuracy | None:
        """The control accuracy over the measured segment seen so far (None before its first window)."""
        s_y = self.measured_sdm()
        if s_y is None:
            return None
        d = self._dirs
        target = self._target_diag[d]
        sel = self._in_band & np.all(target > 0, axis=0)
        power = np.einsum("kii->ik", s_y).real[d]
        with np.errstate(divide="ignore"):
            line_db = 10.0 * np.log10(power[:, sel] / target[:, sel])
        band = self._acc_bands.error_db(power, target)
        worst = np.nanargmax(np.abs(band), axis=1)
        snr = target[:, sel] / self._noise_psd[d][:, sel]
        pairs, ct, cm, pt, pm = [], [], [], [], []
        for a in range(d.size):
            for b in range(a + 1, d.size):
                i, j = d[a], d[b]
                norm = np.sqrt(s_y[sel, i, i].real * s_y[sel, j, j].real)
                tnorm = np.sqrt(self._target[sel, i, i].real * self._target[sel, j, j].real)
                pairs.append(f"{DIRECTIONS[i]}-{DIRECTIONS[j]}")
                cm.append(float(np.mean(np.abs(s_y[sel, i, j]) ** 2 / norm**2)))
                ct.append(float(np.mean(np.abs(self._target[sel, i, j]) ** 2 / tnorm**2)))
                pm.append(float(np.degrees(np.angle(np.sum(s_y[sel, i, j] / norm)))))
                pt.append(float(np.degrees(np.angle(np.sum(self._target[sel, i, j] / tnorm)))))
        spec = self.program.spec
        k = self._acc_avg
        return RandomControlAccuracy(
            directions=tuple(DIRECTIONS[i] for i in d),
            rms_error_db=np.sqrt(np.mean(line_db**2, axis=1)),
            worst_band_db=band[np.arange(d.size), worst],
            worst_band=tuple(self._acc_bands.label(b) for b in worst),
            tolerance_db=np.array([spec.directions[i].tolerance_db for i in d]),
            iterations=self.iterations,
            pretest_s=self.pretest_result.duration_s,
            pretest_reused=self._pretest_reused,
            measured_periods=k,
            control_band_hz=spec.control_band_hz,
            snr_db=np.median(10.0 * np.log10(snr), axis=1),
            noise_rms_db=np.full(d.size, 10.0 / np.log(10.0) * np.sqrt(WELCH_HANN_50_VARIANCE / k)),
            averages=k,
            pairs=tuple(pairs),
            coherence_target=np.array(ct),
            coherence_measured=np.array(cm),
            phase_target_deg=np.array(pt),
            phase_measured_deg=np.array(pm),
        )

    def accuracy_dict(self) -> Mapping | None:
        """:meth:`accuracy` as plain data (for a node's status or a report)."""
        acc = self.accuracy()
        return None if acc is None else acc.as_dict()
