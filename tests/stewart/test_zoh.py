"""The modal exact-ZOH simulator against scipy's dlsim and the matrix exponential."""

import numpy as np
import pytest
from scipy import linalg, signal

from stewart.zoh import ModalZOH


def system_with_real_complex_and_zero_poles():
    # damped oscillator (complex pair), a real pole and a pure integrator (lambda = 0)
    a = np.array([[0.0, 1.0, 0.0, 0.0], [-400.0, -2.0, 0.0, 0.0], [0.0, 0.0, -30.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    b = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, -1.0], [0.0, 0.0]])
    c = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]])
    d = np.array([[0.0, 0.1], [0.0, 0.0], [0.2, 0.0]])
    return a, b, c, d


def test_equals_dlsim():
    a, b, c, d = system_with_real_complex_and_zero_poles()
    fs = 1000.0
    u = np.random.default_rng(0).standard_normal((2, 2000))
    sim = ModalZOH(a, b, c, d, fs)
    assert sim.n_modes == 3  # one pair, two real poles
    y = sim.process(u)
    ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), 1 / fs, method="zoh")
    _, y_ref, _ = signal.dlsim((ad, bd, cd, dd, 1 / fs), u.T)
    np.testing.assert_allclose(y, y_ref.T, rtol=0, atol=1e-10 * np.abs(y_ref).max())


def test_set_state_free_response():
    a, b, c, d = system_with_real_complex_and_zero_poles()
    fs = 1000.0
    x0 = np.array([1.0, -3.0, 2.0, 0.5])
    sim = ModalZOH(a, b, c, d, fs)
    sim.set_state(x0)
    y = sim.process(np.zeros((2, 500)))
    ad = linalg.expm(a / fs)
    x = x0.copy()
    for k in (0, 1, 2, 250, 499):
        xk = np.linalg.matrix_power(ad, k) @ x
        np.testing.assert_allclose(y[:, k], c @ xk, rtol=0, atol=1e-11)


def test_defective_matrix_rejected():
    jordan = np.array([[-1.0, 1.0], [0.0, -1.0]])
    with pytest.raises(ValueError, match="diagonalisable"):
        ModalZOH(jordan, np.eye(2), np.eye(2), np.zeros((2, 2)), 100.0)


def test_projection_is_the_selected_outputs_of_the_mapped_inputs():
    """process_projected(v) = process(input_map @ v)[rows] (to rounding), block by block, with the state
    carried on between the two paths."""
    a, b, c, d = system_with_real_complex_and_zero_poles()
    fs = 1000.0
    rng = np.random.default_rng(3)
    input_map = rng.standard_normal((2, 3))
    v = rng.standard_normal((3, 3000))
    rows = np.array([0, 2])
    ref = ModalZOH(a, b, c, d, fs)
    sim = ModalZOH(a, b, c, d, fs)
    proj = sim.projection(input_map, rows)
    for k in range(0, 2000, 240):
        want = ref.process(input_map @ v[:, k:k + 240])[rows]
        got = sim.process_projected(v[:, k:k + 240], proj)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    # the state is the simulator's: the full path continues where the projected one stopped
    np.testing.assert_allclose(sim.process(input_map @ v[:, 2000:]), ref.process(input_map @ v[:, 2000:]),
                               rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="input_map must have 2 rows"):
        sim.projection(np.eye(3), rows)
