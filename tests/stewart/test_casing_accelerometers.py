"""The casing's own accelerometers: physical a0 plus white noise, independent of the block split."""

import numpy as np

from dsp_kernels.normal import NormalStream
from stewart.accelerometers import CasingAccelerometers

FS = 24000.0


def test_block_split_gives_the_same_stream():
    a0 = np.random.default_rng(0).standard_normal((6, 5000))
    whole = CasingAccelerometers(3e-6, FS, [4472, 7, 1]).process(a0)
    acc = CasingAccelerometers(3e-6, FS, [4472, 7, 1])
    parts = np.hstack([acc.process(a0[:, i:j]) for i, j in ((0, 1), (1, 1700), (1700, 1700), (1700, 5000))])
    np.testing.assert_array_equal(parts, whole)


def test_noise_level_is_the_white_asd():
    asd = 3e-6
    noise = CasingAccelerometers(asd, FS, 3).process(np.zeros((6, 200000)))
    # sigma = ASD sqrt(fs / 2); 2e5 samples give the standard deviation to ~0.2 %.
    np.testing.assert_allclose(noise.std(axis=1), asd * np.sqrt(FS / 2), rtol=0.01)
    assert np.max(np.abs(np.corrcoef(noise) - np.eye(6))) < 0.01


def test_zero_asd_passes_a0_through():
    a0 = np.arange(12.0).reshape(6, 2)
    np.testing.assert_array_equal(CasingAccelerometers(0.0, FS, 0).process(a0), a0)


def test_readings_are_numpys_noise_stream_from_the_seed():
    """The compiled kernel draws the seed's ``standard_normal((n, 6))`` and adds it as numpy would, for
    blocks of 240, 1000 and 24 000 samples."""
    rms = 3e-6 * np.sqrt(FS / 2)
    a0 = np.random.default_rng(1).standard_normal((6, 48000))
    want = NormalStream([4472, 7, 1]).standard_normal((48000, 6)).T * rms + a0
    for block in (240, 1000, 24000):
        acc = CasingAccelerometers(3e-6, FS, [4472, 7, 1])
        np.testing.assert_array_equal(np.hstack([acc.process(a0[:, k:k + block]) for k in range(0, 48000, block)]),
                                      want)
