"""The calibrated tube-window FEM against Table 1 and the structure of Eq. 9-11, 18, 19 and 26."""

import dataclasses

import numpy as np
import pytest

from bench.config import build, load_config
from meter import paper_data
from meter.fem import (
    FemParams,
    build_fem,
    classify_modes,
    fem_model,
    modal_basis,
    modal_model_from_system,
    node_displacements,
    y_along_path,
)

# Relative size below which an entry of C_red, F_dis or a sensor row counts as zero. The eigen-solve
# leaves ~3e-8 of round-off in the symmetry-forbidden entries (K spans ~9 decades, from the axial EA/L
# of an element to the soft clamp springs); the physical couplings are > 1e-2 of the largest entry.
ZERO_REL = 1e-6


@pytest.fixture(scope="module")
def params() -> FemParams:
    return build(FemParams, load_config()["fem"], "fem")


@pytest.fixture(scope="module")
def system(params):
    return build_fem(params)


@pytest.fixture(scope="module")
def model(system):
    return modal_model_from_system(system, 8)


def test_table1_frequencies_order_and_types(model):
    """Table 1's model column: the paper's order and types, rms error <= 5 %, every mode within 10 %."""
    assert model.mode_types == paper_data.MODE_TYPES
    err = model.frequencies_hz / paper_data.TABLE1_MODEL_HZ - 1.0
    assert np.sqrt(np.mean(err**2)) <= 0.05
    assert np.max(np.abs(err)) <= 0.10


def test_fem_model_is_the_modal_model(params, model):
    direct = fem_model(params)
    assert direct.name == "fem"
    np.testing.assert_allclose(direct.frequencies_hz, model.frequencies_hz, rtol=1e-12)
    np.testing.assert_allclose(direct.origin_m, params.origin_m)
    assert direct.window_height_m == pytest.approx(params.geometry.height_m - params.origin_m[2])
    assert np.all(direct.damping_ratios == params.damping_ratio)


def test_modes_are_mass_normalised(system):
    f, v = modal_basis(system, 8)
    np.testing.assert_allclose(v.T @ system.M @ v, np.eye(8), atol=1e-10)
    # K_red = diag(omega^2) (Eq. 10), to the eigen-solver's accuracy (~1e-7 of omega_8^2, see ZERO_REL).
    np.testing.assert_allclose(v.T @ system.K @ v, np.diag((2 * np.pi * f) ** 2), rtol=0,
                               atol=1e-6 * (2 * np.pi * f[-1]) ** 2)


def test_assembled_coriolis_matrix_is_skew(system):
    c = system.C_per_kg_s
    assert np.abs(c + c.T).max() <= 1e-12 * np.abs(c).max()
    n = system.N_per_kg2_s2
    assert np.abs(n - n.T).max() <= 1e-12 * np.abs(n).max()


def test_c_red_pattern_of_eq11(model):
    """Coriolis <-> actuation and in-plane <-> in-plane couple; out-of-plane never with in-plane, nor equal symmetries."""
    c = model.c_red_per_kg_s
    scale = np.abs(c).max()
    assert np.abs(c + c.T).max() <= 1e-12 * scale
    types = model.mode_types
    for i in range(8):
        for j in range(i + 1, 8):
            pair = {types[i], types[j]}
            if pair == {"coriolis", "actuation"} or pair == {"in-plane"}:
                continue
            assert abs(c[i, j]) <= ZERO_REL * scale, (i, j, types[i], types[j])
    # The couplings the paper's Eq. 11 shows as clearly non-zero (>= 1 % of its largest entry).
    for i, j in [(0, 2), (0, 6), (2, 3), (2, 7), (3, 6), (6, 7), (4, 5), (1, 4)]:
        assert abs(c[i, j]) >= 1e-3 * scale, (i, j)
    # The measurement coupling C_red(1,3) has Eq. 11's sign.
    assert np.sign(c[0, 2]) == np.sign(paper_data.C_RED_PER_UNIT_FLOW[0, 2])


def test_f_dis_pattern_of_eq26(params, system):
    """Coriolis modes see a_y and alpha_Rx, actuation modes alpha_Rz, in-plane modes a_x, a_z, alpha_Ry.

    With the origin in the tube plane (y = 0) the pattern is exact; the default origin behind the plane
    adds alpha_Rz = O_y a_x and alpha_Rx = -O_y a_z terms to the in-plane rows (Eq. 26 rows 2, 5, 6).
    """
    in_plane_origin = dataclasses.replace(params, origin_m=np.array([0.0, 0.0, params.origin_m[2]]))
    m0 = fem_model(in_plane_origin)
    allowed = {"coriolis": {1, 3}, "actuation": {5}, "in-plane": {0, 2, 4}}
    scale = np.abs(m0.f_dis).max()
    for i, kind in enumerate(m0.mode_types):
        for col in range(6):
            if col not in allowed[kind]:
                assert abs(m0.f_dis[i, col]) <= ZERO_REL * scale, (i, kind, col)
    # The default origin: the shift rule of ModalModel.shift_origin reproduces the FEM's own F_dis.
    m = modal_model_from_system(system, 8)
    shifted = m0.shift_origin(params.origin_m - in_plane_origin.origin_m)
    np.testing.assert_allclose(shifted.f_dis, m.f_dis, rtol=0, atol=1e-9 * scale)


def test_sensor_rows_of_eq18_eq19(model):
    """y_act sees only the actuation modes (3, 7), y_cor only the Coriolis modes (1, 4, 8), with Eq. 18/19's signs."""
    types = np.array(model.mode_types)
    scale = max(np.abs(model.y_act_row).max(), np.abs(model.y_cor_row).max())
    assert np.all(np.abs(model.y_act_row[types != "actuation"]) <= ZERO_REL * scale)
    assert np.all(np.abs(model.y_cor_row[types != "coriolis"]) <= ZERO_REL * scale)
    assert np.all(np.abs(model.y_act_row[types == "actuation"]) > 1e-3 * scale)
    assert np.all(np.abs(model.y_cor_row[types == "coriolis"]) > 1e-3 * scale)
    np.testing.assert_array_equal(np.sign(model.y_act_row[[2, 6]]), np.sign(paper_data.Y_ACT_ROW[[2, 6]]))
    np.testing.assert_array_equal(np.sign(model.y_cor_row[[0, 3, 7]]), np.sign(paper_data.Y_COR_ROW[[0, 3, 7]]))
    # The actuator pair (Eq. 6) drives only the antisymmetric out-of-plane (actuation) modes.
    assert np.all(np.abs(model.b_act[types != "actuation"]) <= ZERO_REL * np.abs(model.b_act).max())


def test_static_transmissibility_y_cor_over_a_y(system, model):
    """DC gain y_cor / a_y: state space = -sum y_cor_i F_dis_i / omega_i^2 -> full static K^-1 M12 solution."""
    a, b, c, _ = model.state_space(0.0, outputs="act_cor")
    dc_state_space = (-c @ np.linalg.solve(a, b))[1, 2]  # output y_cor, input a_y
    modal_sum = -np.sum(model.y_cor_row * model.f_dis[:, 1] / model.omega_rad_s**2)
    assert dc_state_space == pytest.approx(modal_sum, rel=1e-10)
    y_cor = 0.5 * (system.gamma_s1 + system.gamma_s2)
    full_static = -y_cor @ np.linalg.solve(system.K, system.M12[:, 1])
    # All modes: the modal sum is the static solution; eight modes: within the truncation error.
    all_model = modal_model_from_system(system, system.n_dofs)
    all_sum = -np.sum(all_model.y_cor_row * all_model.f_dis[:, 1] / all_model.omega_rad_s**2)
    # The two differ by the generalised eigen-solve's round-off, which for the low modes that carry the
    # static sum is bounded by eps * omega_max^2 / omega_min^2 (4e-5 here: the spectrum spans 11 decades).
    # Seen: ~1e-9 on one machine, 1.3e-7 on an AMD EPYC host (OpenBLAS picks other kernels per CPU).
    spread = all_model.omega_rad_s.max() ** 2 / all_model.omega_rad_s.min() ** 2
    assert all_sum == pytest.approx(full_static, rel=np.finfo(float).eps * spread)
    assert modal_sum == pytest.approx(full_static, rel=0.02)
    assert full_static < 0  # the tube lags the casing


def test_classification_uses_symmetry_not_index(system):
    _, v = modal_basis(system, 8)
    types = classify_modes(system, v)
    mirrored = system.mirror(v)
    for i, kind in enumerate(types):
        s = v[:, i] @ system.M @ mirrored[:, i]
        assert abs(abs(s) - 1.0) < ZERO_REL
        assert (s > 0) == (kind == "coriolis") or kind == "in-plane"


def test_path_and_node_displacements(system, model):
    _, v = modal_basis(system, 8)
    zeta, y = y_along_path(system, v)
    assert zeta[0] == 0.0 and zeta[-1] == pytest.approx(1.0) and np.all(np.diff(zeta) > 0)
    assert y.shape == (system.n_nodes, 8)
    d = node_displacements(system, v[:, 0])
    np.testing.assert_allclose(d[:, 1], y[:, 0])
    s1 = system.mesh.named["s1"]
    assert y[s1, 0] == pytest.approx(system.gamma_s1 @ v[:, 0])
    # Twist (actuation) mode: no y-motion at the middle of the top (the twist axis, zeta = 0.5).
    mid = system.mesh.named["middle"]
    assert zeta[mid] == pytest.approx(0.5)
    k = model.mode_types.index("actuation")
    assert abs(y[mid, k]) <= ZERO_REL * np.abs(y[:, k]).max()


def test_invalid_parameters_are_rejected(params):
    with pytest.raises(ValueError, match="width_m"):
        dataclasses.replace(params.geometry, width_m=-1.0)
    with pytest.raises(ValueError, match="sensor_x_m"):
        dataclasses.replace(params.geometry, sensor_x_m=params.geometry.width_m)
    with pytest.raises(ValueError, match="wall_thickness_m"):
        dataclasses.replace(params.tube, wall_thickness_m=params.tube.outer_diameter_m)
    with pytest.raises(ValueError, match="rotation_x_n_m_rad"):
        dataclasses.replace(params.clamp, rotation_x_n_m_rad=0.0)
    with pytest.raises(ValueError, match="origin_m"):
        dataclasses.replace(params, origin_m=np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="damping_ratio"):
        dataclasses.replace(params, damping_ratio=1.5)


def test_mesh_converged(params, model):
    """Doubling the elements (half the element length, twice the elements per bend) moves no frequency of
    the eight by more than 0.5 %."""
    mesh = params.mesh
    fine = dataclasses.replace(params, mesh=dataclasses.replace(
        mesh, element_length_m=mesh.element_length_m / 2, min_arc_elements=2 * mesh.min_arc_elements))
    f_fine = fem_model(fine).frequencies_hz
    assert np.max(np.abs(model.frequencies_hz / f_fine - 1.0)) <= 0.005
