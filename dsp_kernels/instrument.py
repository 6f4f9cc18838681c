"""Compiled kernel of the virtual meter's signal path, one call per control-period segment.

Over the segment's samples, in four passes (each a short loop with its state in registers; one loop
for all four kept too many values live at once, and the compiler spilled them to the stack):

1. the drive reference theta_k = phase0 + step j (j the index within the control period) with its sine
   and cosine, and the drive moment M_k = G cos(theta_k);
2. the tube's sensor outputs y = Re(C_w q_k) from the modal states before the sample, then the exact-ZOH
   modal recursion q_{k+1} = p q_k + B_g u_k on u = [M_k; a0_k] (Eq. 8, as
   :func:`dsp_kernels.modal.modal_recursion` runs it, :mod:`meter.simulation`);
3. the sensors' white noise, rms times standard normal draws of the sensors' stream
   (:class:`~dsp_kernels.normal.NormalStream`, drawn as the kernel goes: s1 then s2 per sample, the draws
   :meth:`meter.as_built.SensorNoise.draws` would give);
4. the drive's phase-detector sums (y_act = (s1 - s2)/2 against sin theta, cos theta), the demodulator's
   mixing with 2 sin theta, 2 cos theta and its low-pass sections (Eq. 21-22), the arithmetic of
   :func:`dsp_kernels.demodulation.mix_lowpass`, and the phasor whose argument is the phase difference
   (one ``arctan2`` per output sample afterwards instead of two and a wrap).

Each sample's arithmetic is the same, in the same order, whichever pass runs it.

sin and cos of theta come from a rotation by the step, re-anchored on exact ``sin``/``cos`` every
:data:`ANCHOR_SAMPLES` samples of the control period (at fixed period positions, so the values do not
depend on how the signal arrives in blocks): the rotation's rounding grows to ~1e-14 between anchors,
while the trigonometric functions per sample would cost more than the rest of the loop.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dsp_kernels.compiled import call, call_value
from dsp_kernels.drive_loop import GAIN, OMEGA, PHASE0, _period_end, _startup_period
from dsp_kernels.normal import FI, KI, WI, normal_from

#: The reference's sine and cosine are computed exactly at period positions that are multiples of this,
#: and by rotation in between.
ANCHOR_SAMPLES = 64

#: Rows of the kernel's per-mode coefficient array ``modes`` (m columns).
P_RE, P_IM, C0_RE, C0_IM, C1_RE, C1_IM, BM_RE, BM_IM = range(8)


@numba.njit(cache=True, nogil=True)
def _meter_segment(w, w_start, start, length, offset, amplitude, phase0, step, frequency_hz, modes, q, noise_state,
                   ki, wi, fi, noise_rms, sos, zi, fit, s, moment, frequency, theta_out, phasor):  # pragma: no cover
    m = q.size
    n_sections = sos.shape[0]
    # Pass 1, the drive reference: theta, M_act = amplitude cos theta, and sin/cos for pass 4.
    sn = np.empty(length)
    cs = np.empty(length)
    rot_c = math.cos(step)
    rot_s = math.sin(step)
    # The reference at the segment's first sample, from the anchor at or before it.
    j = offset - offset % ANCHOR_SAMPLES
    cr = math.cos(phase0 + step * float(j))
    sr = math.sin(phase0 + step * float(j))
    while j < offset:
        cr, sr = cr * rot_c - sr * rot_s, sr * rot_c + cr * rot_s
        j += 1
    for k in range(length):
        j = offset + k
        th = phase0 + step * float(j)
        if j % ANCHOR_SAMPLES == 0:
            cr = math.cos(th)
            sr = math.sin(th)
        t = start + k
        theta_out[t] = th
        moment[t] = amplitude * cr
        frequency[t] = frequency_hz
        sn[k] = sr
        cs[k] = cr
        cr, sr = cr * rot_c - sr * rot_s, sr * rot_c + cr * rot_s
    # Pass 2, the tube: sensor outputs from the state before each sample (D = 0), the terms summed in mode
    # order as they come, then q <- p q + B_g [M; a0]. Complex locals: numba's complex products are these
    # formulas term by term (p q = (p_r a - p_i b) + i (p_r b + p_i a), Re(c q) = c_r a - c_i b).
    qc = q.copy()
    pc = np.empty(m, dtype=np.complex128)
    c0 = np.empty(m, dtype=np.complex128)
    c1 = np.empty(m, dtype=np.complex128)
    for i in range(m):
        pc[i] = complex(modes[P_RE, i], modes[P_IM, i])
        c0[i] = complex(modes[C0_RE, i], modes[C0_IM, i])
        c1[i] = complex(modes[C1_RE, i], modes[C1_IM, i])
    bm_re = modes[BM_RE].copy()
    bm_im = modes[BM_IM].copy()
    for k in range(length):
        t = start + k
        tw = t - w_start
        mk = moment[t]
        y0 = 0.0
        y1 = 0.0
        for i in range(m):
            qi = qc[i]
            y0 += (c0[i] * qi).real
            y1 += (c1[i] * qi).real
            pq = pc[i] * qi
            qc[i] = complex(pq.real + (w[tw, i] + bm_re[i] * mk), pq.imag + (w[tw, m + i] + bm_im[i] * mk))
        s[0, t] = y0
        s[1, t] = y1
    for i in range(m):
        q[i] = qc[i]
    # Pass 3, the sensors' noise.
    if noise_rms != 0.0:
        r0, r1, r2, r3 = noise_state[0], noise_state[1], noise_state[2], noise_state[3]
        for k in range(length):
            t = start + k
            d0, r0, r1, r2, r3 = normal_from(r0, r1, r2, r3, ki, wi, fi)
            d1, r0, r1, r2, r3 = normal_from(r0, r1, r2, r3, ki, wi, fi)
            s[0, t] = s[0, t] + noise_rms * d0
            s[1, t] = s[1, t] + noise_rms * d1
        noise_state[0], noise_state[1], noise_state[2], noise_state[3] = r0, r1, r2, r3
    # Pass 4, the phase detector's sums, the demodulator's mixing and low-pass, the phasor.
    z = np.empty((2, n_sections, 4))  # filter states, channel innermost
    for sec in range(n_sections):
        for c in range(4):
            z[0, sec, c] = zi[sec, c, 0]
            z[1, sec, c] = zi[sec, c, 1]
    x = np.empty(4)
    acc_ys, acc_yc, acc_ss, acc_sc, acc_cc = fit[0], fit[1], fit[2], fit[3], fit[4]
    for k in range(length):
        t = start + k
        y0 = s[0, t]
        y1 = s[1, t]
        sr = sn[k]
        cr = cs[k]
        ya = 0.5 * (y0 - y1)
        acc_ys += sr * ya
        acc_yc += cr * ya
        acc_ss += sr * sr
        acc_sc += sr * cr
        acc_cc += cr * cr
        two_s = 2.0 * sr
        two_c = 2.0 * cr
        x[0] = y0 * two_s
        x[1] = y0 * two_c
        x[2] = y1 * two_s
        x[3] = y1 * two_c
        # sosfilt's section recursion, term by term in its order, the four channels side by side.
        for sec in range(n_sections):
            g0, g1, g2, g4, g5 = sos[sec, 0], sos[sec, 1], sos[sec, 2], sos[sec, 4], sos[sec, 5]
            for c in range(4):
                xc = x[c]
                yc = g0 * xc + z[0, sec, c]
                z[0, sec, c] = g1 * xc - g4 * yc + z[1, sec, c]
                z[1, sec, c] = g2 * xc - g5 * yc
                x[c] = yc
        # -z1 conj(z2), z_i = LPF(2 s_i sin) + i LPF(2 s_i cos): its argument is Delta phi (Eq. 23-24, 14).
        phasor[0, t] = -(x[0] * x[2] + x[1] * x[3])
        phasor[1, t] = x[0] * x[3] - x[1] * x[2]
    fit[0], fit[1], fit[2], fit[3], fit[4] = acc_ys, acc_yc, acc_ss, acc_sc, acc_cc
    for sec in range(n_sections):
        for c in range(4):
            zi[sec, c, 0] = z[0, sec, c]
            zi[sec, c, 1] = z[1, sec, c]


def meter_segment(w: np.ndarray, w_start: int, start: int, length: int, offset: int, amplitude: float,
                  phase0: float, step: float, frequency_hz: float, modes: np.ndarray, q: np.ndarray,
                  noise_state: np.ndarray, noise_rms: float, sos: np.ndarray, zi: np.ndarray, fit: np.ndarray,
                  s: np.ndarray, moment: np.ndarray, frequency: np.ndarray, theta: np.ndarray,
                  phasor: np.ndarray) -> None:
    """The meter's tube, sensors, drive reference and demodulator mixing + low-pass over one segment, in place.

    The segment is samples ``start .. start + length - 1`` of the block arrays, positions
    ``offset .. offset + length - 1`` of one control period (within which the drive's amplitude, phase and
    step are fixed).

    Parameters
    ----------
    w : (n_w, 2m) float64, C-contiguous
        The casing part of the modal inputs, B_g[:, 1:] a0 (ZOH gain included), sample by sample: Re in
        columns 0..m-1, Im in m..2m-1; row ``t - w_start`` belongs to block sample t.
    w_start : int
        Block sample of ``w``'s first row.
    start, length, offset : int
        First block sample, number of samples, position of the first one within its control period.
    amplitude, phase0, step : float
        Signed moment amplitude s G [N m], reference phase at the period start [rad], phase step per
        sample 2 pi f / fs [rad]: M_act = amplitude cos(phase0 + step j).
    frequency_hz : float
        Drive frequency of the period [Hz] (written to ``frequency``).
    modes : (8, m) float64
        Per mode: Re and Im of the discrete pole p_i = exp(lambda_i dt), of the weighted output rows of
        s1 and of s2 (y = Re(c q)), and of the ZOH input gain of M_act (rows :data:`P_RE` .. :data:`BM_IM`).
    q : (m,) complex128
        Modal states before the segment (in/out).
    noise_state : (4,) uint64
        The sensors' noise stream (:attr:`dsp_kernels.normal.NormalStream.state`, advanced in place): per
        sample one standard normal draw for s1, then one for s2 (neither read nor advanced if ``noise_rms``
        is 0).
    noise_rms : float
        Sensor noise RMS [m]: s_i = y_i + noise_rms draw_i.
    sos : (n_sections, 6) float64
        Demodulator low-pass sections (a0 = 1).
    zi : (n_sections, 4, 2) float64
        Their states for the four mixer channels (in/out), ``sosfilt``'s layout.
    fit : (5,) float64
        Phase-detector sums of y_act sin, y_act cos, sin^2, sin cos, cos^2 (added to).
    s : (2, n) float64
        Output: measured s1, s2 [m].
    moment, frequency, theta : (n,) float64
        Output: drive moment [N m], drive frequency [Hz], reference phase [rad].
    phasor : (2, n) float64
        Output: Re and Im of -z1 conj(z2) with z1 = f0 + i f1, z2 = f2 + i f3 [m^2], f0 .. f3 the low-passed
        s1 2 sin, s1 2 cos, s2 2 sin, s2 2 cos [m] (not kept: ``zi`` holds their state); its argument is
        Delta phi = phi1 - phi2 + pi (Eq. 23-24, 14).
    """
    call(_meter_segment, "meter_segment", w, w_start, start, length, offset, amplitude, phase0, step, frequency_hz,
         modes, q, noise_state, KI, WI, FI, noise_rms, sos, zi, fit, s, moment, frequency, theta, phasor)


@numba.njit(cache=True, nogil=True)
def _meter_block(w, start, stop, sample, period, polarity, fs_hz, loop, gains, fit, startup_samples, sweep_f,
                 sweep_moment, record_m, record_y, modes, q, noise_state, ki, wi, fi, noise_rms, sos, zi, s, moment,
                 frequency, theta_out, phasor, last):  # pragma: no cover
    pos = start
    while pos < stop:
        # the drive's next segment, as :meth:`meter.drive.Drive.next_segment_parameters` forms it
        offset = sample % period
        length = min(stop - pos, period - offset)
        _meter_segment(w, 0, pos, length, offset, polarity * loop[GAIN], loop[PHASE0], loop[OMEGA] / fs_hz,
                       loop[OMEGA] / (2 * np.pi), modes, q, noise_state, ki, wi, fi, noise_rms, sos, zi, fit, s,
                       moment, frequency, theta_out, phasor)
        if sample < startup_samples:  # the start-up's record of M_act and y_act = (s1 - s2)/2
            for k in range(length):
                t = pos + k
                record_m[sample + k] = moment[t]
                record_y[sample + k] = 0.5 * (s[0, t] - s[1, t])
        pos += length
        sample += length
        if sample % period == 0:
            starting = startup_samples > 0 and sample <= startup_samples
            amplitude, error, locked = _period_end(fit, loop, gains, not starting)
            last[0] += 1.0
            last[1] = float(sample)
            last[2] = amplitude
            last[3] = error
            last[4] = 1.0 if locked else 0.0
            if starting and _startup_period(loop, sample, period, sweep_f, sweep_moment, startup_samples):
                return sample  # the record is complete: the caller fits it and designs the loops
    return sample


def meter_block(w: np.ndarray, start: int, stop: int, sample: int, period: int, polarity: int, fs_hz: float,
                loop: np.ndarray, gains: np.ndarray, fit: np.ndarray, startup: tuple, modes: np.ndarray,
                q: np.ndarray, noise_state: np.ndarray, noise_rms: float, sos: np.ndarray, zi: np.ndarray,
                s: np.ndarray, moment: np.ndarray, frequency: np.ndarray, theta: np.ndarray, phasor: np.ndarray,
                last: np.ndarray) -> int:
    """Block samples ``start .. stop - 1`` with the drive running, in place: :func:`meter_segment` per control
    period segment and, at each period end, the drive's own period steps
    (:func:`dsp_kernels.drive_loop.period_end`, and during the start-up
    :func:`dsp_kernels.drive_loop.startup_period` with the start-up's record), so that a block costs one
    call. It returns early where the start-up's record is complete, for the caller to fit it.

    Parameters
    ----------
    w : (n, 2m) float64, C-contiguous
        The casing part of the modal inputs of the whole block (row t: block sample t).
    start, stop : int
        The block samples to run.
    sample : int
        The drive's absolute sample index of block sample ``start`` (its period position is ``sample %
        period``).
    period : int
        Samples per control period.
    polarity : int
        The drive's polarity s (+1 or -1): M_act = s G cos(theta).
    fs_hz : float
        Sample rate [Hz].
    loop, gains : float64 arrays
        The drive's loop state (in/out) and constants (:mod:`dsp_kernels.drive_loop`).
    fit : (5,) float64
        The phase detector's sums of the current period (in/out).
    startup : tuple
        (startup_samples, sweep_f, sweep_moment, record_m, record_y) as
        :meth:`meter.drive.Drive.kernel_startup` gives them: the start-up's length [samples], sweep [Hz per
        period] and moment [N m], and its record (moment [N m] and y_act [m] by absolute sample, written here).
    modes, q, noise_state, noise_rms, sos, zi, s, moment, frequency, theta, phasor :
        As :func:`meter_segment`.
    last : (5,) float64
        Periods ended here (added to) and the last one's end sample, |y_act| [m], phase error [rad] and
        lock (1/0), for the drive's status.

    Returns
    -------
    int
        The drive's sample index where the call stopped: that of ``stop``, or the end of the start-up.
    """
    startup_samples, sweep_f, sweep_moment, record_m, record_y = startup
    return int(call_value(_meter_block, "meter_block", w, start, stop, sample, period, polarity, fs_hz, loop, gains,
                          fit, startup_samples, sweep_f, sweep_moment, record_m, record_y, modes, q, noise_state, KI,
                          WI, FI, noise_rms, sos, zi, s, moment, frequency, theta, phasor, last))


@numba.njit(cache=True, nogil=True)
def _modal_outputs(w, modes, q, y):  # pragma: no cover
    m = q.size
    n = w.shape[0]
    st = np.empty((2, m))  # as in _meter_segment: Re q, Im q
    for i in range(m):
        st[0, i] = q[i].real
        st[1, i] = q[i].imag
    for t in range(n):
        y0 = 0.0
        y1 = 0.0
        for i in range(m):
            a = st[0, i]
            b = st[1, i]
            y0 += modes[C0_RE, i] * a - modes[C0_IM, i] * b
            y1 += modes[C1_RE, i] * a - modes[C1_IM, i] * b
            st[0, i] = (modes[P_RE, i] * a - modes[P_IM, i] * b) + w[t, i]
            st[1, i] = (modes[P_RE, i] * b + modes[P_IM, i] * a) + w[t, m + i]
        y[0, t] = y0
        y[1, t] = y1
    for i in range(m):
        q[i] = complex(st[0, i], st[1, i])


def modal_outputs(w: np.ndarray, modes: np.ndarray, q: np.ndarray, y: np.ndarray) -> None:
    """The modal recursion q <- p q + w and two outputs y = Re(c q) (before each sample), in place.

    The tube alone (the meter with its drive off, and :meth:`meter.simulation.ModalSimulator.process`): the
    recursion and output terms of :func:`meter_segment` without the drive, noise and demodulator.

    Parameters
    ----------
    w : (n, 2m) float64, C-contiguous
        Modal inputs (ZOH gain included), sample by sample: Re in columns 0..m-1, Im in m..2m-1.
    modes : (8, m) float64
        Per-mode coefficients as :func:`meter_segment` takes them (rows :data:`P_RE` .. :data:`C1_IM` used).
    q : (m,) complex128
        Modal states before the block (in/out).
    y : (2, n) float64
        Output: y[:, k] = Re(c q_k) from the state before sample k.
    """
    call(_modal_outputs, "modal_outputs", w, modes, q, y)
