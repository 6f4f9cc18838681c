"""The colocated accelerometers, the 24-bit DAQ, and the reconstruction of a0 (Eq. 30)."""

import numpy as np
import pytest

from dsp_kernels.normal import NormalStream
from bench.config import build, load_config
from stewart import geometry as g
from stewart.accelerometers import (
    AccelerometerArray,
    CasingReconstructor,
    cartesian_from_legs,
    casing_from_cartesian,
    casing_from_legs,
)
from stewart.excitation import MultiSine, MultiSineParams
from stewart.linear import LinearPlatform
from stewart.params import PlatformParams

FS = 24000.0


def platform_params(overrides=None) -> PlatformParams:
    cfg = load_config(overrides={"platform": overrides} if overrides else None)
    return build(PlatformParams, cfg["platform"], "platform")


@pytest.fixture(scope="module")
def params():
    return platform_params()


@pytest.fixture(scope="module")
def record(params):
    """1 s of platform response to the default multi-sine."""
    cfg = load_config()
    ms = MultiSine(build(MultiSineParams, cfg["excitation"]["multisine"], "excitation.multisine"), FS)
    return LinearPlatform(params, FS).process(ms.next(int(FS)))


def test_noise_is_block_size_invariant(params):
    acc = np.zeros((6, 24000))
    whole = AccelerometerArray(params.accelerometer, FS).process(acc).volts
    for bs in (240, 1000, 7):
        sensors = AccelerometerArray(params.accelerometer, FS)
        parts = [sensors.process(acc[:, i : i + bs]).volts for i in range(0, 24000, bs)]
        np.testing.assert_array_equal(np.hstack(parts), whole)


def test_noise_level_matches_asd(params):
    sensors = AccelerometerArray(params.accelerometer, FS)
    out = sensors.process(np.zeros((6, 48000))).acceleration
    sigma = params.accelerometer.noise_asd_m_s2_rthz * np.sqrt(FS / 2)
    # 48000 samples: the RMS estimate's relative standard deviation is 1/sqrt(2 * 48000) = 0.3 %
    np.testing.assert_allclose(out.std(axis=1), sigma, rtol=0.02)
    # channels independent
    corr = np.corrcoef(out)
    assert np.abs(corr - np.eye(6)).max() < 0.02


def test_quantisation_and_clipping():
    p = platform_params({"accelerometer": {"noise_asd_m_s2_rthz": 0.0, "bits": 12}}).accelerometer
    sensors = AccelerometerArray(p, FS)
    q = sensors.quantum_v
    assert q == pytest.approx(20.0 / 4096)
    acc = np.linspace(-150.0, 150.0, 6 * 1000).reshape(6, 1000)  # beyond +-98 m/s^2: clips
    blk = sensors.process(acc)
    codes = blk.volts / q
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)
    v_true = acc * p.sensitivity_v_per_m_s2
    inside = np.abs(v_true) < p.range_v - q
    assert np.all(np.abs(blk.volts - v_true)[inside] <= q / 2 + 1e-12)
    assert blk.volts.max() == pytest.approx(p.range_v - q) and blk.volts.min() == pytest.approx(-p.range_v)
    over = np.abs(v_true) > p.range_v
    np.testing.assert_allclose(blk.volts[over], np.where(v_true[over] > 0, p.range_v - q, -p.range_v))
    assert blk.n_clipped >= np.count_nonzero(over) > 0


def test_reconstruction_is_the_true_casing_acceleration_without_noise(params, record):
    # Eq. 30 on the true leg accelerations returns the platform's Cartesian acceleration exactly, and the
    # transport to O the casing acceleration
    np.testing.assert_allclose(cartesian_from_legs(params, record.leg_acceleration), record.platform_acceleration,
                               rtol=0, atol=1e-12 * np.abs(record.platform_acceleration).max())
    np.testing.assert_allclose(casing_from_cartesian(params, record.platform_acceleration),
                               record.casing_acceleration, rtol=0, atol=1e-13)


def test_reconstruction_within_quantisation(params, record):
    p = platform_params({"accelerometer": {"noise_asd_m_s2_rthz": 0.0}})
    meas = AccelerometerArray(p.accelerometer, FS).process(record.leg_acceleration)
    a0 = CasingReconstructor(p).process(meas.acceleration)
    # each reading is off by at most q/2 (in m/s^2); the 6x6 map spreads that by its row sums
    q = AccelerometerArray(p.accelerometer, FS).quantum_v / p.accelerometer.sensitivity_v_per_m_s2
    bound = np.abs(g.transport_matrix(p.meter_origin_m) @ g.sensor_to_cartesian(p.legs)).sum(axis=1) * q / 2
    err = np.abs(a0 - record.casing_acceleration).max(axis=1)
    assert np.all(err <= bound * (1 + 1e-9))
    assert meas.n_clipped == 0


def test_reconstruction_error_is_the_mapped_noise(params, record):
    meas = AccelerometerArray(params.accelerometer, FS).process(record.leg_acceleration)
    a0 = casing_from_legs(params, meas.acceleration)
    err = a0 - record.casing_acceleration
    sigma = params.accelerometer.noise_asd_m_s2_rthz * np.sqrt(FS / 2)
    m = g.transport_matrix(params.meter_origin_m) @ g.sensor_to_cartesian(params.legs)
    expected = sigma * np.sqrt(np.sum(m**2, axis=1))  # independent channels (quantisation adds < 1e-3)
    # 24000 samples: RMS estimate within a few 0.5 % standard deviations
    np.testing.assert_allclose(np.sqrt(np.mean(err**2, axis=1)), expected, rtol=0.03)
    # the noise is small next to the signal at the default levels
    assert np.all(expected < 0.01 * np.sqrt(np.mean(record.casing_acceleration**2, axis=1)))


@pytest.mark.parametrize("bad", [np.zeros((5, 3)), np.full((6, 3), np.nan)])
def test_bad_input(params, bad):
    with pytest.raises(ValueError, match="leg_acc"):
        AccelerometerArray(params.accelerometer, FS).process(bad)


def test_readings_are_the_seeds_noise_stream(params, record):
    """The compiled DAQ draws the seed's ``standard_normal((n, 6))`` stream (numpy's arithmetic below)."""
    p = params.accelerometer
    sensors = AccelerometerArray(p, FS)
    noise = NormalStream(p.seed).standard_normal((24000, 6))
    a = record.leg_acceleration
    top = 2 ** (p.bits - 1)
    code = np.clip(np.round(((a + noise.T * sensors.noise_rms_m_s2) * p.sensitivity_v_per_m_s2) / sensors.quantum_v),
                   -top, top - 1)
    blk = sensors.process(a)
    np.testing.assert_array_equal(blk.volts, code * sensors.quantum_v)
    np.testing.assert_array_equal(blk.acceleration, code * sensors.quantum_v / p.sensitivity_v_per_m_s2)
