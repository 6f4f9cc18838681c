"""The compiled modal-recursion kernel against scipy.signal.lfilter, and its block-size invariance."""

import numpy as np
import pytest
from scipy import signal

from dsp_kernels import compiled, daq, demodulation, modal
from dsp_kernels.normal import NormalStream


def _case(seed: int, m: int = 5, n: int = 24000):
    rng = np.random.default_rng(seed)
    radius = 1 - 10 ** rng.uniform(-5, -2, m)  # lightly damped poles near the unit circle, as the tube's
    p = radius * np.exp(1j * rng.uniform(0, np.pi, m))
    p[0] = p[0].real  # one real pole
    w = rng.standard_normal((2 * m, n))
    q0 = rng.standard_normal(m) + 1j * rng.standard_normal(m)
    return p.astype(complex), q0, w


@pytest.mark.parametrize("seed", [0, 1])
def test_matches_lfilter(seed):
    p, q0, w = _case(seed)
    m = p.size
    q = q0.copy()
    z = np.empty_like(w)
    modal.modal_recursion(p, q, w, z)
    for i in range(m):
        ref, zf = signal.lfilter([0.0, 1.0], [1.0, -p[i]], w[i] + 1j * w[m + i], zi=q0[i:i + 1])
        got = z[i] + 1j * z[m + i]
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
        assert abs(q[i] - zf[0]) <= 1e-12 * abs(zf[0])
    assert compiled.first_call_s["modal_recursion"] >= 0


def test_block_size_invariance_is_exact():
    p, q0, w = _case(2)
    whole_q = q0.copy()
    whole = np.empty_like(w)
    modal.modal_recursion(p, whole_q, w, whole)
    for block in (240, 1000, 24000):
        q = q0.copy()
        parts = []
        for k in range(0, w.shape[1], block):
            wk = np.ascontiguousarray(w[:, k:k + block])
            zk = np.empty_like(wk)
            modal.modal_recursion(p, q, wk, zk)
            parts.append(zk)
        np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
        np.testing.assert_array_equal(q, whole_q)


def _sections_case(seed: int, nr: int = 2, npair: int = 3, n: int = 24000):
    rng = np.random.default_rng(seed)
    p_real = 1 - 10 ** rng.uniform(-4, -2, nr)
    pc = (1 - 10 ** rng.uniform(-4, -2, npair)) * np.exp(1j * rng.uniform(0.01, 1.0, npair))
    g = 10 ** rng.uniform(-5, -3, npair) * np.exp(1j * rng.uniform(0, 2 * np.pi, npair))
    den = np.column_stack([np.ones(npair), -2 * pc.real, np.abs(pc) ** 2])
    num = np.column_stack([np.zeros(npair), g, -g * np.conj(pc)])
    coeffs = dict(real_b1=1e-4 * rng.uniform(0.5, 2, nr), real_a1=-p_real, num_r=num.real.copy(),
                  num_i=num.imag.copy(), den=den)
    states = dict(zi_real=rng.standard_normal(nr), zi_a=rng.standard_normal((npair, 2, 2)),
                  zi_b=rng.standard_normal((npair, 2, 2)))
    return coeffs, states, rng.standard_normal((nr + 2 * npair, n))


def _run_sections(coeffs, states, w):
    st = {k: v.copy() for k, v in states.items()}
    z = np.empty_like(w)
    modal.real_modal_sections(coeffs["real_b1"], coeffs["real_a1"], st["zi_real"], coeffs["num_r"],
                                coeffs["num_i"], coeffs["den"], st["zi_a"], st["zi_b"], w, z)
    return z, st


@pytest.mark.parametrize("seed", [3, 4])
def test_real_sections_equal_lfilter_to_the_bit(seed):
    c, st, w = _sections_case(seed)
    z, out = _run_sections(c, st, w)
    nr, npair = c["real_b1"].size, c["den"].shape[0]
    for j in range(nr):
        ref, zf = signal.lfilter([0.0, c["real_b1"][j]], [1.0, c["real_a1"][j]], w[j], zi=st["zi_real"][j:j + 1])
        np.testing.assert_array_equal(z[j], ref)
        assert out["zi_real"][j] == zf[0]
    for j in range(npair):
        rows = w[[nr + j, nr + npair + j]]
        a, za = signal.lfilter(c["num_r"][j], c["den"][j], rows, axis=1, zi=st["zi_a"][j])
        b, zb = signal.lfilter(c["num_i"][j], c["den"][j], rows, axis=1, zi=st["zi_b"][j])
        np.testing.assert_array_equal(z[nr + j], a[0] - b[1])
        np.testing.assert_array_equal(z[nr + npair + j], a[1] + b[0])
        np.testing.assert_array_equal(out["zi_a"][j], za)
        np.testing.assert_array_equal(out["zi_b"][j], zb)


def test_real_sections_block_size_invariance_is_exact():
    c, st, w = _sections_case(5)
    whole, _ = _run_sections(c, st, w)
    for block in (240, 1000, 24000):
        state = {k: v.copy() for k, v in st.items()}
        parts = []
        for k in range(0, w.shape[1], block):
            z, state = _run_sections(c, state, np.ascontiguousarray(w[:, k:k + block]))
            parts.append(z)
        np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)


def test_mix_lowpass_equals_mixing_then_sosfilt_to_the_bit():
    from meter.lowpass import LowPassParams, design_sos

    rng = np.random.default_rng(6)
    n, fs = 24000, 24000.0
    theta = 2 * np.pi * 150.3 / fs * np.arange(n) + 0.4
    s = 5e-6 * np.stack([np.sin(theta + 0.1), np.sin(theta - 3.0)]) + 1e-9 * rng.standard_normal((2, n))
    sos = design_sos(LowPassParams(), fs)
    zi0 = 1e-7 * rng.standard_normal((sos.shape[0], 4, 2))
    ref = 2.0 * np.stack([np.sin(theta), np.cos(theta)])
    mixed = np.concatenate([s[0] * ref, s[1] * ref])
    want, zf = signal.sosfilt(sos, mixed, axis=-1, zi=zi0)
    for block in (240, 1000, 24000):
        zi = zi0.copy()
        parts = []
        for k in range(0, n, block):
            out = np.empty((4, min(block, n - k)))
            demodulation.mix_lowpass(np.ascontiguousarray(s[:, k:k + block]), np.sin(theta[k:k + block]),
                                np.cos(theta[k:k + block]), sos, zi, out)
            parts.append(out)
        np.testing.assert_array_equal(np.concatenate(parts, axis=1), want)
        np.testing.assert_array_equal(zi, zf)


def test_quantise_equals_numpy_to_the_bit_and_counts_the_clipped():
    rng = np.random.default_rng(7)
    n, rms, sens, bits = 24000, 0.3, 0.10197, 12  # few bits and a big signal: many readings clip
    q, top = 2 * 10.0 / 2**bits, 2 ** (bits - 1)
    a = 60.0 * rng.standard_normal((6, n))
    noise = rng.standard_normal((n, 6))
    code = np.clip(np.round(((a + noise.T * rms) * sens) / q), -top, top - 1)
    volts, acc = np.empty((6, n)), np.empty((6, n))
    clipped = daq.quantise(a, noise, rms, sens, q, float(top), volts, acc)
    np.testing.assert_array_equal(volts, code * q)
    np.testing.assert_array_equal(acc, code * q / sens)
    assert clipped == np.count_nonzero((code == -top) | (code == top - 1)) > 0


def test_draw_quantise_draws_the_streams_noise_and_equals_quantise_to_the_bit():
    """The noise drawn in the kernel is the stream's ``standard_normal((n, 6))``, for any block split, and
    the stream is left where that draw leaves it."""
    rng = np.random.default_rng(8)
    n, rms, sens, bits = 24000, 0.3, 0.10197, 12  # few bits and a big signal: many readings clip
    q, top = 2 * 10.0 / 2**bits, 2 ** (bits - 1)
    a = 60.0 * rng.standard_normal((6, n))
    ref_rng = NormalStream(9)
    noise = ref_rng.standard_normal((n, 6))
    code = np.clip(np.round(((a + noise.T * rms) * sens) / q), -top, top - 1)
    after = ref_rng.standard_normal(4)
    for block in (240, 1000, 24000):
        gen = NormalStream(9)
        volts, acc = np.empty((6, n)), np.empty((6, n))
        clipped = 0
        for k in range(0, n, block):
            sl = slice(k, k + block)
            v, x = np.empty((6, min(block, n - k))), np.empty((6, min(block, n - k)))
            clipped += daq.draw_quantise(np.ascontiguousarray(a[:, sl]), gen, rms, sens, q, float(top), v, x)
            volts[:, sl], acc[:, sl] = v, x
        np.testing.assert_array_equal(volts, code * q)
        np.testing.assert_array_equal(acc, code * q / sens)
        assert clipped == np.count_nonzero((code == -top) | (code == top - 1)) > 0
        np.testing.assert_array_equal(gen.standard_normal(4), after)
    assert compiled.first_call_s["draw_quantise"] >= 0

