"""Drive shaping: random-force levels from the platform's variance gains, flat-casing multi-sine."""

from dataclasses import replace

import numpy as np
import pytest

from bench.config import build, load_config
from stewart.drive_shaping import RandomForces, casing_variance_gains, flat_casing_multisine, random_force_levels
from stewart.excitation import ExcitationParams
from stewart.linear import LinearPlatform
from stewart.params import PlatformParams

FS = 24000.0


@pytest.fixture(scope="module")
def platform():
    return build(PlatformParams, load_config()["platform"], "platform")


@pytest.fixture(scope="module")
def excitation():
    return build(ExcitationParams, load_config()["excitation"], "excitation")


def test_random_forces_block_split_and_levels(excitation):
    rms = np.array([0.6, 0.0, 0.3, 0.1, 0.0, 0.05])
    whole = RandomForces(excitation.random, rms, FS, seed=5).next(48000)
    src = RandomForces(excitation.random, rms, FS, seed=5)
    parts = np.hstack([src.next(n) for n in (1, 999, 24000, 23000)])
    np.testing.assert_array_equal(parts, whole)
    assert np.all(whole[rms == 0] == 0)
    # 2 s of a 550 Hz wide band: ~2000 independent samples, RMS to ~2 %.
    np.testing.assert_allclose(whole.std(axis=1)[rms > 0], rms[rms > 0], rtol=0.06)


def test_random_forces_direction_does_not_depend_on_the_others(excitation):
    one = RandomForces(excitation.random, np.array([0, 0, 0.2, 0, 0, 0]), FS, seed=9).next(2000)
    all_ = RandomForces(excitation.random, np.full(6, 0.2), FS, seed=9).next(2000)
    np.testing.assert_array_equal(one[2], all_[2])


def test_random_forces_rejects_bad_levels(excitation):
    with pytest.raises(ValueError, match="force_rms"):
        RandomForces(excitation.random, np.array([1.0, -1, 0, 0, 0, 0]), FS, seed=0)


def test_random_force_levels_closed_form():
    g = np.diag([4.0, 1.0, 0.25, 9.0, 1.0, 16.0])
    a = np.array([0.2, 0.1, 0.05, 0.3, 0.0, 0.4])
    np.testing.assert_allclose(random_force_levels(g, a), a / np.sqrt(np.diag(g)), rtol=1e-12)


def test_random_force_levels_unreachable_target_raises():
    g = np.ones((6, 6))  # every direction excites every output equally: unequal targets are unreachable
    with pytest.raises(ValueError, match="cannot be reached"):
        random_force_levels(g, np.array([1.0, 0, 0, 0, 0, 0]))


def test_random_force_levels_reach_the_casing_rms(platform, excitation):
    """Forces from the gains, run through the platform, give the intended casing RMS (within sampling).

    The casing responds mostly near the suspension's lightly damped modes, so its RMS over T seconds
    scatters by about 8 % at T = 9 s (12 seeds); over 120 s by 1.0-1.4 %, which makes the 8 % tolerance
    more than 5 standard deviations. The record runs in 10 s blocks (bounded memory)."""
    target = np.array([0.05, 0.05, 0.05, 0.25, 0.25, 0.25])
    gains = casing_variance_gains(platform, excitation.random, FS)
    forces = random_force_levels(gains, target)
    np.testing.assert_allclose(np.sqrt(gains @ forces**2), target, rtol=1e-6)
    plat, src = LinearPlatform(platform, FS), RandomForces(excitation.random, forces, FS, seed=1)
    plat.process(src.next(24000))  # the start-up transient, not counted
    blocks = [plat.process(src.next(240000)).casing_acceleration for _ in range(12)]
    rms = np.sqrt(np.mean([np.mean(a**2, axis=1) for a in blocks], axis=0))
    np.testing.assert_allclose(rms, target, rtol=0.08)


def test_flat_casing_multisine_is_flat_at_the_casing(platform, excitation):
    params = replace(excitation.multisine, rephase_every_period=False)
    target = np.array([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
    ms = flat_casing_multisine(platform, params, target, FS)
    n = int(FS * params.period_s)
    block = LinearPlatform(platform, FS).process(ms.next(6 * n))  # transients decay as exp(-t / 0.26 s)
    last = block.casing_acceleration[:, 5 * n:]
    np.testing.assert_allclose(last.std(axis=1), target, rtol=1e-3)
    spectrum = np.abs(np.fft.rfft(last, axis=1))
    lines = np.round(params.line_frequencies_hz * params.period_s).astype(int)
    line_amp = spectrum[:, lines]
    # Every line carries the same amplitude in a given direction (flat spectrum).
    np.testing.assert_allclose(line_amp / line_amp.mean(axis=1, keepdims=True), 1.0, atol=2e-3)
