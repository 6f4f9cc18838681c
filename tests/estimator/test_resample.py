"""Streaming polyphase resampling equals scipy.signal.resample_poly on the whole record, any block size."""

import numpy as np
import pytest
from scipy import signal

from estimator.resample import StreamingResampler, rational_ratio


@pytest.mark.parametrize(("fs_in", "fs_out"), [(6000.0, 24000.0), (25600.0, 24000.0), (44100.0, 24000.0),
                                               (48000.0, 24000.0), (24000.0, 24000.0)])
@pytest.mark.parametrize("block", [240, 1000, 24000])
def test_blocks_equal_resample_poly(fs_in, fs_out, block):
    up, down = rational_ratio(fs_in, fs_out)
    assert fs_in * up / down == pytest.approx(fs_out, rel=1e-12)
    x = np.random.default_rng(1).standard_normal((3, 30011))
    ref = signal.resample_poly(x, up, down, axis=-1)
    rs = StreamingResampler(up, down, 3)
    out = [rs.process(x[:, k:k + block]) for k in range(0, x.shape[1], block)]
    kept = rs._buf.shape[1]
    y = np.concatenate([*out, rs.flush()], axis=1)
    assert y.shape == ref.shape
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # memory: what is kept between blocks is bounded by the filter, not by the record
    assert kept <= block + 2 * 10 * max(up, down) // up + 2 * down


def test_irrational_ratio_is_refused():
    with pytest.raises(ValueError, match="rational"):
        rational_ratio(np.pi * 1000, 24000.0)
