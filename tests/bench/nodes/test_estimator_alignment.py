"""The estimator node's alignment buffers: the first n held samples, whatever blocks they came in."""

import numpy as np
import pytest

from bench.nodes.estimator_node import _take_first


@pytest.mark.parametrize("channels", [None, 6], ids=["phase (1-D)", "accelerometers (6, n)"])
def test_take_first_equals_splitting_the_joined_blocks(channels):
    rng = np.random.default_rng(11)
    for _ in range(200):
        widths = rng.integers(1, 40, size=rng.integers(1, 8))
        parts = [rng.standard_normal(w if channels is None else (channels, w)) for w in widths]
        joined = np.concatenate(parts, axis=-1)
        n = int(rng.integers(1, joined.shape[-1] + 1))
        head, rest = _take_first(list(parts), n)
        np.testing.assert_array_equal(head, joined[..., :n])  # exact: a copy, never arithmetic
        assert head.flags.c_contiguous
        tail = np.concatenate(rest, axis=-1) if rest else joined[..., :0]
        np.testing.assert_array_equal(tail, joined[..., n:])
        assert all(r.shape[-1] > 0 for r in rest)  # nothing empty is held


def test_take_first_joins_only_the_blocks_it_needs():
    parts = [np.full((2, 10), k, dtype=float) for k in range(5)]
    head, rest = _take_first(parts, 15)
    assert head.shape == (2, 15) and len(rest) == 4
    assert rest[0].shape == (2, 5) and rest[0].base is parts[1]  # the split block's rest is a view
    assert all(r is p for r, p in zip(rest[1:], parts[2:], strict=True))  # the others are untouched
