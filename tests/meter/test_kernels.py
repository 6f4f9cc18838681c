"""The compiled modal-recursion kernel against scipy.signal.lfilter, and its block-size invariance."""

import numpy as np
import pytest
from scipy import signal

from meter import kernels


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
    m, n = p.size, w.shape[1]
    q = q0.copy()
    z = np.empty_like(w)
    kernels.modal_recursion(p, q, w, z)
    for i in range(m):
        ref, zf = signal.lfilter([0.0, 1.0], [1.0, -p[i]], w[i] + 1j * w[m + i], zi=q0[i:i + 1])
        got = z[i] + 1j * z[m + i]
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
        assert abs(q[i] - zf[0]) <= 1e-12 * abs(zf[0])
    assert kernels.first_call_s is not None and kernels.first_call_s >= 0


def test_block_size_invariance_is_exact():
    p, q0, w = _case(2)
    whole_q = q0.copy()
    whole = np.empty_like(w)
    kernels.modal_recursion(p, whole_q, w, whole)
    for block in (240, 1000, 24000):
        q = q0.copy()
        parts = []
        for k in range(0, w.shape[1], block):
            wk = np.ascontiguousarray(w[:, k:k + block])
            zk = np.empty_like(wk)
            kernels.modal_recursion(p, q, wk, zk)
            parts.append(zk)
        np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
        np.testing.assert_array_equal(q, whole_q)
