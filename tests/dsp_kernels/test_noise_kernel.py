"""The white-noise kernel against numpy's Generator (the same draws, to the bit) and its block-size invariance."""

import numpy as np
import pytest

from dsp_kernels import compiled, noise


@pytest.mark.parametrize("n_ch, seed", [(2, [7301, 4]), (6, 99)])
def test_add_white_noise_equals_numpy_to_the_bit(n_ch, seed):
    x = np.random.default_rng(5).standard_normal((n_ch, 10_000))
    rms = 0.37
    ref = x + rms * np.random.default_rng(seed).standard_normal((x.shape[1], n_ch)).T
    out = np.empty_like(x)
    noise.add_white_noise(np.random.default_rng(seed), rms, x, out)
    np.testing.assert_array_equal(out, ref)
    # in place, and on a strided view
    y = np.asfortranarray(x)
    noise.add_white_noise(np.random.default_rng(seed), rms, y, y)
    np.testing.assert_array_equal(y, ref)
    assert compiled.first_call_s["add_white_noise"] >= 0


def test_add_white_noise_block_size_invariance_is_exact():
    x = np.zeros((6, 24_000))
    whole = np.empty_like(x)
    noise.add_white_noise(np.random.default_rng(3), 1.0, x, whole)
    for block in (240, 1000, 24_000):
        rng = np.random.default_rng(3)
        split = np.empty_like(x)
        for k in range(0, x.shape[1], block):
            noise.add_white_noise(rng, 1.0, x[:, k:k + block], split[:, k:k + block])
        np.testing.assert_array_equal(split, whole)


def test_standard_normal_into_equals_numpy_to_the_bit():
    out = np.empty((5000, 2))
    noise.standard_normal_into(np.random.default_rng([7301, 8]), out)
    np.testing.assert_array_equal(out, np.random.default_rng([7301, 8]).standard_normal((5000, 2)))
    with pytest.raises(ValueError, match="contiguous"):
        noise.standard_normal_into(np.random.default_rng(0), out.T)
