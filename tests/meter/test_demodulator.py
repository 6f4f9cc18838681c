"""Phase demodulator (Eq. 20-24) on synthetic sensor signals with known phases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from bench.config import ConfigError, build, load_config
from meter.demodulator import DemodulatorParams, PhaseDemodulator, wrapped_difference
from meter.lowpass import LowPassParams, design_sos, response

FS_HZ = 24000.0
F_DRIVE_HZ = 88.3
S_RAD_S_PER_KG = -2668.0  # any non-zero sensitivity; the order of the paper model's (rad s/kg)


@pytest.fixture(scope="module")
def lowpass():
    return build(LowPassParams, load_config()["meter"]["lowpass"], "meter.lowpass")


@pytest.fixture(scope="module")
def params():
    return build(DemodulatorParams, load_config()["meter"]["demodulator"], "meter.demodulator")


def _signals(n, phi1, phi2, a1=5.1e-6, a2=4.9e-6, theta0=0.4):
    """s1 = a1 sin(theta + phi1), s2 = a2 sin(theta + phi2 + pi): the sensors on either side of the twist axis."""
    theta = theta0 + 2 * np.pi * F_DRIVE_HZ / FS_HZ * np.arange(n)
    return a1 * np.sin(theta + phi1), a2 * np.sin(theta + phi2 + np.pi), theta


def test_constant_phase_difference(lowpass, params):
    phi1, phi2 = 0.004, -0.003
    s1, s2, theta = _signals(48000, phi1, phi2)
    demod = PhaseDemodulator(lowpass, params, FS_HZ, S_RAD_S_PER_KG)
    out = demod.process(s1, s2, theta)
    settled = out.index >= 24000
    # Mixing leaves a 2 f ripple attenuated by |L(2 f)| in each sensor's phase; in Delta phi it cancels
    # to first order, leaving 2 |L(2 f)| |sin(Delta phi)| at most (reached: the bound is the first-order
    # amplitude; the margin covers the second-order terms, O(|L(2 f)|) relative).
    ripple = 2 * abs(response(lowpass, np.array([2 * F_DRIVE_HZ]), FS_HZ)[0])
    dphi = out.delta_phi[settled]
    assert np.max(np.abs(dphi - (phi1 - phi2))) < ripple * abs(phi1 - phi2) * (1 + 1e-2)
    assert np.mean(dphi) == pytest.approx(phi1 - phi2, abs=1e-7)
    assert np.mean(out.phi1[settled]) == pytest.approx(phi1, abs=2e-3)
    np.testing.assert_allclose(out.flow, out.delta_phi / S_RAD_S_PER_KG, rtol=1e-15)


def test_zero_flow_wraps_to_zero(lowpass, params):
    """The sensors 180 degrees apart (Eq. 14's +pi) give Delta phi near 0, not near +-pi or 2 pi."""
    s1, s2, theta = _signals(24000, 0.0, 0.0)
    out = PhaseDemodulator(lowpass, params, FS_HZ, S_RAD_S_PER_KG).process(s1, s2, theta)
    assert np.max(np.abs(out.delta_phi[out.index >= 12000])) < 1e-9


def test_block_size_invariance(lowpass, params):
    s1, s2, theta = _signals(30000, 0.002, -0.001)
    whole = PhaseDemodulator(lowpass, params, FS_HZ, S_RAD_S_PER_KG).process(s1, s2, theta)
    cuts = [0, 1, 240, 241, 1000, 7777, 24000, 30000]
    demod = PhaseDemodulator(lowpass, params, FS_HZ, S_RAD_S_PER_KG)
    parts = [demod.process(s1[a:b], s2[a:b], theta[a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    np.testing.assert_array_equal(np.concatenate([p.index for p in parts]), whole.index)
    dphi = np.concatenate([p.delta_phi for p in parts])
    assert np.max(np.abs(dphi - whole.delta_phi)) < 1e-12 * np.max(np.abs(whole.delta_phi))


def test_decimation_aligned_to_absolute_index(lowpass):
    s1, s2, theta = _signals(5000, 0.002, -0.001)
    full = PhaseDemodulator(lowpass, DemodulatorParams(1), FS_HZ, S_RAD_S_PER_KG).process(s1, s2, theta)
    demod = PhaseDemodulator(lowpass, DemodulatorParams(24), FS_HZ, S_RAD_S_PER_KG)
    parts = [demod.process(s1[a:b], s2[a:b], theta[a:b]) for a, b in ((0, 13), (13, 2400), (2400, 5000))]
    index = np.concatenate([p.index for p in parts])
    np.testing.assert_array_equal(index, np.arange(0, 5000, 24))
    np.testing.assert_allclose(
        np.concatenate([p.delta_phi for p in parts]), full.delta_phi[index], rtol=0, atol=1e-15
    )


def test_white_sensor_noise_gives_the_expected_phase_noise(lowpass, params):
    """sigma_dphi^2 = 8 sigma_n^2 B / (fs A^2) for independent white noise sigma_n on both sensors.

    Per sensor, LPF(2 n sin theta) has variance 4 sigma_n^2 B / fs (B: the filter's one-sided noise
    bandwidth); divided by A^2 it is the phase variance, and Delta phi adds two of them.
    """
    n, amplitude, sigma_n = 20 * 24000, 5e-6, 1.6e-7
    s1, s2, theta = _signals(n, 0.0, 0.0, a1=amplitude, a2=amplitude)
    rng = np.random.default_rng(11)
    s1 = s1 + sigma_n * rng.standard_normal(n)
    s2 = s2 + sigma_n * rng.standard_normal(n)
    out = PhaseDemodulator(lowpass, params, FS_HZ, S_RAD_S_PER_KG).process(s1, s2, theta)
    impulse = signal.sosfilt(design_sos(lowpass, FS_HZ), np.r_[1.0, np.zeros(48000)])
    bandwidth = 0.5 * FS_HZ * np.sum(impulse**2)  # one-sided equivalent noise bandwidth [Hz]
    expected = np.sqrt(8 * sigma_n**2 * bandwidth / (FS_HZ * amplitude**2))
    # 19 s of a ~5 Hz-wide process: ~200 independent values, std of the estimate ~5 %.
    measured = np.std(out.delta_phi[out.index >= 24000])
    assert measured == pytest.approx(expected, rel=0.15)


def test_bad_input_raises(lowpass, params):
    demod = PhaseDemodulator(lowpass, params, FS_HZ, S_RAD_S_PER_KG)
    s1, s2, theta = _signals(100, 0.0, 0.0)
    s1[5] = np.nan
    with pytest.raises(ValueError, match="s1"):
        demod.process(s1, s2, theta)
    with pytest.raises(ValueError, match="lengths"):
        demod.process(s2[:50], s2, theta)
    with pytest.raises(ValueError, match="sensitivity"):
        PhaseDemodulator(lowpass, params, FS_HZ, 0.0)
    with pytest.raises(ConfigError, match="output_decimation"):
        build(DemodulatorParams, {"output_decimation": 0}, "meter.demodulator")


def test_wrapped_difference_equals_numpy_mod_to_the_bit():
    rng = np.random.default_rng(17)
    phi1, phi2 = rng.uniform(-np.pi, np.pi, (2, 100_000))
    # the edges: a full turn (pi - (-pi)), equal phases, signed zeros, tiny negative differences
    phi1[:6], phi2[:6] = [np.pi, np.pi, 0.0, 0.0, -1e-17, -1e-300], [-np.pi, np.pi, -0.0, 1e-300, 0.0, 0.0]
    ref = np.mod(phi1 - phi2, 2 * np.pi) - np.pi
    got = wrapped_difference(phi1, phi2)
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))


@pytest.mark.parametrize("decimation", [1, 7])
def test_phasor_outputs_equal_the_two_phase_outputs(lowpass, decimation):
    """process_phasor (the instrument's path: one arctan2 of -z1 conj z2) against process_filtered (two)."""
    rng = np.random.default_rng(23)
    n = 5000
    filtered = 1e-6 * rng.standard_normal((4, n))
    filtered[:, :3] = [[-1.0, 1.0, 2.0], [0.0, 0.0, 0.0], [1.0, 1.0, -3.0], [0.0, 0.0, 0.0]]  # Delta phi -pi, -pi, 0
    z1, z2 = filtered[0] + 1j * filtered[1], filtered[2] + 1j * filtered[3]
    phasor = np.vstack([(-z1 * np.conj(z2)).real, (-z1 * np.conj(z2)).imag])
    p = DemodulatorParams(output_decimation=decimation)
    two = PhaseDemodulator(lowpass, p, FS_HZ, S_RAD_S_PER_KG)
    one = PhaseDemodulator(lowpass, p, FS_HZ, S_RAD_S_PER_KG)
    for a, b in ((0, 1234), (1234, n)):
        ref = two.process_filtered(filtered[:, a:b])
        index, delta_phi, flow = one.process_phasor(np.ascontiguousarray(phasor[:, a:b]), b - a)
        np.testing.assert_array_equal(index, ref.index)
        np.testing.assert_allclose(delta_phi, ref.delta_phi, rtol=0, atol=1e-15)
        np.testing.assert_allclose(flow, ref.flow, rtol=1e-12, atol=1e-18)
        assert np.all((delta_phi >= -np.pi) & (delta_phi < np.pi))
