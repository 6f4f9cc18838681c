"""The fused meter kernel against numpy/scipy references of each step, and its block-size invariance."""

import numpy as np
import pytest
from scipy import signal

from dsp_kernels import compiled, instrument
from dsp_kernels.normal import NormalStream


def _case(seed: int, m: int, n: int):
    """Lightly damped poles, random gains and inputs, a 3rd-order Butterworth low-pass."""
    rng = np.random.default_rng(seed)
    p = (1 - 10 ** rng.uniform(-5, -3, m)) * np.exp(1j * rng.uniform(0.005, 0.2, m))
    modes = np.vstack([p.real, p.imag, rng.standard_normal((4, m)), 1e-4 * rng.standard_normal((2, m))])
    casing = 1e-6 * rng.standard_normal((6, 2 * m))
    a0 = 0.05 * rng.standard_normal((6, n))
    q0 = 1e-6 * (rng.standard_normal(m) + 1j * rng.standard_normal(m))
    sos = signal.butter(3, 5.0, fs=24000.0, output="sos")
    # a state the filter reaches (from a signal of the sensors' size), not an arbitrary one
    _, zi0 = signal.sosfilt(sos, 1e-4 * rng.standard_normal((4, 2400)), axis=-1, zi=np.zeros((sos.shape[0], 4, 2)))
    drive = dict(amplitude=2e-3 * rng.uniform(0.5, 1.5), phase0=rng.uniform(0, 2 * np.pi),
                 step=2 * np.pi * rng.uniform(40, 300) / 24000.0)
    return modes, casing, a0, q0, sos, zi0, drive


def _run(modes, casing, a0, q0, sos, zi0, drive, noise_rms, seed, cuts, period):
    """The kernel over the samples 0..n-1 (period positions offset0 + k), split at ``cuts``."""
    n = a0.shape[1]
    q, zi, fit = q0.copy(), zi0.copy(), np.zeros(5)
    noise_state = NormalStream(seed).state
    s, moment, freq, theta, phasor = np.empty((2, n)), np.empty(n), np.empty(n), np.empty(n), np.empty((2, n))
    w = np.ascontiguousarray(a0.T @ casing)
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        # the segments never cross a period boundary
        pos = a
        while pos < b:
            length = min(b - pos, period - pos % period)
            instrument.meter_segment(w, 0, pos, length, pos % period, drive["amplitude"], drive["phase0"],
                                     drive["step"], 88.0, modes, q, noise_state, noise_rms, sos, zi, fit, s, moment,
                                     freq, theta, phasor)
            pos += length
    return dict(s=s, moment=moment, theta=theta, phasor=phasor, q=q, zi=zi, fit=fit, freq=freq,
                noise_state=noise_state)


def _reference(modes, casing, a0, q0, sos, zi0, drive, noise_rms, seed, period):
    """The same steps with numpy and scipy: trigonometry, lfilter per mode, the noise, np.dot, sosfilt."""
    m = modes.shape[1]
    n = a0.shape[1]
    j = np.arange(n) % period
    theta = drive["phase0"] + drive["step"] * j
    moment = drive["amplitude"] * np.cos(theta)
    bg = np.empty((m, 7), dtype=complex)
    bg[:, 0] = modes[6] + 1j * modes[7]
    bg[:, 1:] = (casing[:, :m] + 1j * casing[:, m:]).T
    inputs = bg @ np.vstack([moment, a0])
    p = modes[0] + 1j * modes[1]
    q_hist = np.empty((m, n), dtype=complex)
    q_end = np.empty(m, dtype=complex)
    for i in range(m):
        # lfilter([0, 1], [1, -p]) with zi = q0: y[k] is the state before sample k
        q_hist[i], zf = signal.lfilter([0.0, 1.0], [1.0, -p[i]], inputs[i], zi=q0[i:i + 1])
        q_end[i] = zf[0]
    c = np.vstack([modes[2] + 1j * modes[3], modes[4] + 1j * modes[5]])
    s = (c @ q_hist).real
    if noise_rms:
        s = s + noise_rms * NormalStream(seed).standard_normal((n, 2)).T  # per sample s1, then s2
    sn, cs = np.sin(theta), np.cos(theta)
    ya = 0.5 * (s[0] - s[1])
    fit = np.array([np.dot(sn, ya), np.dot(cs, ya), np.dot(sn, sn), np.dot(sn, cs), np.dot(cs, cs)])
    mixed = np.vstack([s[0] * 2 * sn, s[0] * 2 * cs, s[1] * 2 * sn, s[1] * 2 * cs])
    filtered, zf = signal.sosfilt(sos, mixed, axis=-1, zi=zi0)
    # Delta phi = mod(phi1 - phi2, 2 pi) - pi (Eq. 24) is the argument of -z1 conj(z2)
    z1, z2 = filtered[0] + 1j * filtered[1], filtered[2] + 1j * filtered[3]
    delta_phi = np.mod(np.angle(z1) - np.angle(z2), 2 * np.pi) - np.pi
    return dict(s=s, moment=moment, theta=theta, filtered=filtered, q=q_end, zi=zf, fit=fit, delta_phi=delta_phi)


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("m, noise_rms, seed", [(5, 7e-8, 11), (8, 0.0, 12), (3, 1e-9, 13)])
def test_meter_segment_matches_numpy_and_scipy(m, noise_rms, seed):
    period = 1200
    case = _case(seed, m, 5000)
    n = case[2].shape[1]
    got = _run(*case, noise_rms, seed, [0, 700, 1200, 3333, n], period)
    ref = _reference(*case, noise_rms, seed, period)
    # The reference's sin/cos per sample vs the kernel's rotation between exact anchors (~1e-14), and
    # the summation order of the modal terms: rounding only.
    for key in ("s", "moment", "q"):
        assert _rel(got[key], ref[key]) < 1e-12, key
    # The low-pass (5 Hz at 24 kHz: poles within 1e-3 of 1) magnifies its inputs' rounding: ~1e-12 seen.
    assert _rel(got["zi"], ref["zi"]) < 1e-10
    # The phasor: |z1| |z2| and the argument Delta phi.
    phasor = got["phasor"][0] + 1j * got["phasor"][1]
    f = ref["filtered"]
    np.testing.assert_allclose(np.abs(phasor), np.abs(f[0] + 1j * f[1]) * np.abs(f[2] + 1j * f[3]), rtol=1e-9)
    assert np.max(np.abs(np.angle(phasor) - ref["delta_phi"])) < 1e-9 * np.max(np.abs(ref["delta_phi"]))
    np.testing.assert_array_equal(got["theta"], ref["theta"])  # the same formula, element by element
    assert _rel(got["fit"], ref["fit"]) < 1e-11
    assert np.all(got["freq"] == 88.0)
    # The stream advanced by two draws per sample with noise, not at all without.
    stream = NormalStream(seed)
    if noise_rms:
        stream.standard_normal((n, 2))
    np.testing.assert_array_equal(got["noise_state"], stream.state)
    assert compiled.first_call_s["meter_segment"] >= 0


def test_meter_segment_block_size_invariance_is_exact():
    period = 1200
    case = _case(21, 8, 24000)
    whole = _run(*case, 7e-8, 3, [0, 24000], period)
    for block in (240, 1000, 24000):
        cuts = list(range(0, 24000, block)) + [24000]
        split = _run(*case, 7e-8, 3, cuts, period)
        for key, value in whole.items():
            np.testing.assert_array_equal(split[key], value, err_msg=f"{key}, blocks of {block}")
    odd = _run(*case, 7e-8, 3, [0, 1, 63, 64, 65, 1199, 1201, 5000, 24000], period)
    for key, value in whole.items():
        np.testing.assert_array_equal(odd[key], value, err_msg=key)


@pytest.mark.parametrize("m, seed", [(4, 31), (8, 32)])
def test_modal_outputs_matches_lfilter_and_is_block_size_invariant(m, seed):
    modes, _, _, q0, _, _, _ = _case(seed, m, 10)
    rng = np.random.default_rng(seed)
    n = 24000
    w = 1e-8 * rng.standard_normal((n, 2 * m))
    p = modes[0] + 1j * modes[1]
    c = np.vstack([modes[2] + 1j * modes[3], modes[4] + 1j * modes[5]])
    q_hist = np.empty((m, n), dtype=complex)
    q_end = np.empty(m, dtype=complex)
    for i in range(m):
        q_hist[i], zf = signal.lfilter([0.0, 1.0], [1.0, -p[i]], w[:, i] + 1j * w[:, m + i], zi=q0[i:i + 1])
        q_end[i] = zf[0]
    ref = (c @ q_hist).real
    q = q0.copy()
    whole = np.empty((2, n))
    instrument.modal_outputs(w, modes, q, whole)
    assert _rel(whole, ref) < 1e-12
    assert _rel(q, q_end) < 1e-12
    for block in (240, 1000, 24000):
        qb = q0.copy()
        split = np.empty((2, n))
        for k in range(0, n, block):
            instrument.modal_outputs(np.ascontiguousarray(w[k:k + block]), modes, qb, split[:, k:k + block])
        np.testing.assert_array_equal(split, whole)
        np.testing.assert_array_equal(qb, q)
