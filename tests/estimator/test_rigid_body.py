"""Rigid combination of accelerometers (Eq. 30) against hand calculations."""

import numpy as np
import pytest

from estimator.rigid_body import default_measured, rigid_combination, sensor_row


def _reading(n, r, a0):
    """What an accelerometer at r with axis n reads: n . (a + alpha x r), written out by hand."""
    a, al = np.asarray(a0[:3]), np.asarray(a0[3:])
    return float(np.dot(n, a + np.cross(al, r)))


def test_sensor_row_x_axis_at_plus_y_reads_minus_0p2_alpha_z():
    # alpha_z x (0, 0.2, 0) = (-0.2 alpha_z, 0, 0): an x-sensor there reads a_x - 0.2 alpha_Rz
    np.testing.assert_allclose(sensor_row((1, 0, 0), (0, 0.2, 0)), [1, 0, 0, 0, 0, -0.2], atol=1e-15)


def test_two_z_sensors_give_a_z_and_alpha_ry_by_hand():
    d = 0.25
    rows = [sensor_row((0, 0, 1), (-d, 0, 0)), sensor_row((0, 0, 1), (d, 0, 0))]
    comb = rigid_combination(rows, measured=["a_z", "alpha_Ry"])
    # s1 = a_z + d alpha_y, s2 = a_z - d alpha_y  (r x n = (0, -x, 0) for n = z):
    # a_z = (s1 + s2) / 2, alpha_Ry = (s1 - s2) / (2 d)
    m = np.zeros((6, 2))
    m[2] = [0.5, 0.5]
    m[4] = [1 / (2 * d), -1 / (2 * d)]
    np.testing.assert_allclose(comb.matrix, m, atol=1e-12)
    assert comb.measured == ("a_z", "alpha_Ry")
    assert [a.direction for a in comb.assumptions] == ["a_x", "a_y", "alpha_Rx", "alpha_Rz"]


def test_six_or_more_sensors_recover_a0_with_an_origin_shift():
    rng = np.random.default_rng(5)
    origin = np.array([0.01, -0.02, 0.03])
    axes = [(1, 0, 0), (1, 0, 0), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1), (0, 0, 1), (0.6, 0.8, 0)]
    pos = rng.uniform(-0.2, 0.2, (len(axes), 3))
    a0 = rng.standard_normal((6, 50))
    readings = np.array([[_reading(np.asarray(n) / np.linalg.norm(n), p - origin, a0[:, k]) for k in range(50)]
                         for n, p in zip(axes, pos, strict=True)])
    comb = rigid_combination([sensor_row(n, p - origin) for n, p in zip(axes, pos, strict=True)])
    assert comb.measured == ("a_x", "a_y", "a_z", "alpha_Rx", "alpha_Ry", "alpha_Rz")
    assert comb.residual_dof == 2 and comb.assumptions == ()
    np.testing.assert_allclose(comb.process(readings), a0, atol=1e-12)


def test_missing_directions_are_assumptions_zero_or_a_fraction():
    rows = [sensor_row((0, 1, 0), (0, 0, 0)), sensor_row((0, 0, 1), (0, 0, 0))]
    assert default_measured(np.array(rows)) == ("a_y", "a_z")
    comb = rigid_combination(rows, assumptions={"alpha_Rx": ("a_y", 2.0)})
    out = comb.process(np.array([[1.0], [3.0]]))
    np.testing.assert_allclose(out[:, 0], [0, 1, 3, 2, 0, 0])
    text = [a.describe() for a in comb.assumptions]
    assert "alpha_Rx = 2 x a_y (not measured)" in text and "a_x = 0 (not measured)" in text


def test_rank_deficient_sensors_are_refused():
    rows = [sensor_row((0, 0, 1), (0.1, 0, 0)), sensor_row((0, 0, 1), (0.1, 0, 0))]
    with pytest.raises(ValueError, match="do not determine"):
        rigid_combination(rows, measured=["a_z", "alpha_Ry"])
    with pytest.raises(ValueError, match="not measured"):
        rigid_combination(rows[:1], measured=["a_z"], assumptions={"alpha_Rx": ("a_y", 1.0)})
