"""The 1-D reduction (Section 5.1) against the single-degree-of-freedom closed form and the rigid-body law."""

import numpy as np
import pytest

from meter.modal import ModalModel
from meter.one_dof import A_Y, one_dof_reduction, rigid_transport
from meter.origin_shift import zero_crossing_height_m
from meter.paper_model import PaperModelParams, paper_model


@pytest.fixture(scope="module")
def paper():
    return paper_model(PaperModelParams())


def test_mass_spring_parameters_and_transfer_are_the_sdof_closed_form(paper):
    red = one_dof_reduction(paper)
    i = red.mode
    phi = paper.y_cor_row[i]
    w = paper.omega_rad_s[i]
    zeta = paper.damping_ratios[i]
    assert red.mass_kg == pytest.approx(1.0 / phi**2, rel=1e-14)
    assert red.stiffness_n_m == pytest.approx(w**2 / phi**2, rel=1e-14)
    assert red.frequency_hz == pytest.approx(paper.frequencies_hz[i], rel=1e-12)
    assert red.damping_ratio == pytest.approx(zeta, rel=1e-12)
    f = np.array([1.0, 20.0, 39.7, 39.8, 87.0, 300.0])
    wf = 2 * np.pi * f
    # Base-excited single DOF: x_rel / a = -(m_e/m) / (w_n^2 - w^2 + 2 j zeta w_n w).
    closed = -(red.participating_mass_kg / red.mass_kg) / (w**2 - wf**2 + 2j * zeta * w * wf)
    np.testing.assert_allclose(red.transfer(f), closed, rtol=1e-12)
    # The same as the mode-i term of the full model's y_cor <- a_y modal sum (Eq. 25).
    mode_term = -phi * paper.f_dis[i, A_Y] / (w**2 - wf**2 + 2j * zeta * w * wf)
    np.testing.assert_allclose(red.transfer(f), mode_term, rtol=1e-12)


def test_origin_is_where_the_rotation_term_vanishes(paper):
    red = one_dof_reduction(paper)
    z0 = zero_crossing_height_m(paper, red.mode)
    np.testing.assert_allclose(red.origin_shift_m, [0.0, 0.0, z0])
    assert 0.008 < z0 < 0.012  # Fig. 11b: z/h ~ 0.4 with h = 25 mm
    shifted = paper.shift_origin(red.origin_shift_m)
    assert abs(shifted.f_dis[red.mode, 3]) < 1e-12 * abs(paper.f_dis[red.mode, 3])
    m = red.as_modal_model()
    assert m.n_modes == 1 and m.y_act_row[0] == 0.0
    np.testing.assert_allclose(m.f_dis[0, [0, 2, 3, 4, 5]], 0.0)


def test_rigid_transport_keeps_the_modal_force(paper):
    """F' a0' = F a0 for any rigid casing motion (the law of ModalModel.shift_origin)."""
    rng = np.random.default_rng(5)
    d = np.array([0.003, -0.02, 0.011])
    a0 = rng.standard_normal(6)
    shifted = paper.shift_origin(d)
    np.testing.assert_allclose(shifted.f_dis @ (rigid_transport(d) @ a0), paper.f_dis @ a0, rtol=1e-12, atol=1e-18)


def test_bad_input():
    m = ModalModel("t", [10.0, 20.0], 0.01, ("in-plane", "actuation"), np.zeros((2, 2)), np.ones((2, 6)),
                   np.ones(2), np.ones(2), -np.ones(2))
    with pytest.raises(ValueError, match="coriolis"):
        one_dof_reduction(m)
    with pytest.raises(ValueError, match="shift_m"):
        rigid_transport([0.0, 1.0])
