"""Loop geometry, mesh and assembly bookkeeping of the tube-window FEM."""

import dataclasses

import numpy as np
import pytest

from bench.config import build, load_config
from bench.runs.models import nominal_model
from meter.fem import FemParams, build_fem, rigid_body_modes
from meter.fem.assembly import assemble_tube
from meter.fem.geometry import build_mesh


@pytest.fixture(scope="module")
def params() -> FemParams:
    return build(FemParams, load_config()["fem"], "fem")


def _mesh(params, element_length_m, **geometry):
    g = dataclasses.replace(params.geometry, **geometry)
    return build_mesh(g.width_m, g.height_m, g.corner_radius_m, g.foot_length_m, g.stub_length_m,
                      g.sensor_x_m, g.actuator_x_m, element_length_m, params.mesh.min_arc_elements)


def test_mesh_is_mirror_symmetric_with_named_nodes(params):
    mesh = _mesh(params, params.mesh.element_length_m)
    mirrored = mesh.nodes[mesh.mirror_node()] * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(mirrored, mesh.nodes, atol=1e-15)
    np.testing.assert_allclose(mesh.zeta + mesh.zeta[::-1], 1.0, atol=1e-12)
    g = params.geometry
    named = mesh.named
    assert mesh.nodes[named["s1"], 0] == pytest.approx(-g.sensor_x_m)
    assert mesh.nodes[named["s2"], 0] == pytest.approx(g.sensor_x_m)
    assert mesh.nodes[named["act1"], 0] == pytest.approx(-g.actuator_x_m)
    assert mesh.nodes[named["act2"], 0] == pytest.approx(g.actuator_x_m)
    for key in ("s1", "s2", "act1", "act2", "middle"):
        assert mesh.nodes[named[key], 2] == pytest.approx(g.height_m)
    # Clamps at the bottom of the stubs, on both sides of the middle.
    assert mesh.nodes[0, 2] == pytest.approx(-g.stub_length_m)
    assert mesh.nodes[0, 0] == pytest.approx(-(0.5 * g.width_m - g.foot_length_m))
    assert np.all(np.linalg.norm(np.diff(mesh.nodes, axis=0), axis=1) <= params.mesh.element_length_m + 1e-12)


def test_named_nodes_exist_at_every_mesh_density(params):
    """Lumped masses and sensors sit on the same material points whatever the element size."""
    coarse = _mesh(params, 4 * params.mesh.element_length_m)
    fine = _mesh(params, params.mesh.element_length_m / 3)
    for key in coarse.named:
        np.testing.assert_allclose(coarse.nodes[coarse.named[key]], fine.nodes[fine.named[key]], atol=1e-12)
        assert coarse.zeta[coarse.named[key]] == pytest.approx(fine.zeta[fine.named[key]], abs=2e-3)
    # The centre line length converges (chords of the bends approach the arcs).
    assert fine.length_m == pytest.approx(coarse.length_m, rel=2e-3)


def test_loop_variants_build(params):
    """Without foot (portal) and without stub: the path stays connected and symmetric."""
    for geometry in ({"foot_length_m": 0.0}, {"stub_length_m": 0.0}, {"foot_length_m": 0.0, "stub_length_m": 0.0}):
        mesh = _mesh(params, params.mesh.element_length_m, **geometry)
        assert mesh.zeta[mesh.named["middle"]] == pytest.approx(0.5)
        steps = np.linalg.norm(np.diff(mesh.nodes, axis=0), axis=1)
        assert steps.min() > 0 and steps.max() <= params.mesh.element_length_m + 1e-12


def test_corner_radius_must_fit(params):
    with pytest.raises(ValueError, match="corner radius"):
        _mesh(params, params.mesh.element_length_m, stub_length_m=0.5 * params.geometry.corner_radius_m)


def test_m12_is_mass_times_rigid_body_motion(params):
    """A rigid casing translation moves every node with it: the a_y column of M12 sums the tube's mass."""
    system = build_fem(params)
    tube = params.tube
    mass_per_length = tube.density_kg_m3 * tube.area_m2 + params.fluid_density_kg_m3 * tube.bore_area_m2
    lumped = 2 * (params.masses.sensor_kg + params.masses.actuator_kg) + params.masses.middle_kg
    total = mass_per_length * system.mesh.length_m + lumped
    phi = rigid_body_modes(system.nodes, params.origin_m)[system.free_dofs]
    # Clamp nodes are free (springs), so the free DOFs carry the whole mass: 1^T M12 over y-DOFs = total.
    y_rows = system.free_dofs % 6 == 1
    assert np.sum(system.M12[y_rows, 1]) == pytest.approx(total, rel=1e-9)
    np.testing.assert_allclose(system.M12, system.M @ phi, rtol=1e-12, atol=1e-18)
    # A rigid motion strains the tube nowhere (K12 = 0 in Eq. 1): the tube's own stiffness annihilates Phi.
    k_tube, _, _, _ = assemble_tube(system.nodes, system.mesh.elements, tube, params.fluid_density_kg_m3)
    phi_full = rigid_body_modes(system.nodes, params.origin_m)
    scale = np.abs(k_tube).max() * np.abs(phi_full).max()
    assert np.abs(k_tube @ phi_full).max() <= 1e-12 * scale


def test_gamma_vectors(params):
    system = build_fem(params)
    named = system.mesh.named
    assert system.gamma_s1[system.dof_index(named["s1"], 1)] == 1.0
    assert np.count_nonzero(system.gamma_s1) == 1 and np.count_nonzero(system.gamma_s2) == 1
    r_m = 2 * params.geometry.actuator_x_m
    assert system.gamma_act[system.dof_index(named["act1"], 1)] == pytest.approx(1 / r_m)
    assert system.gamma_act[system.dof_index(named["act2"], 1)] == pytest.approx(-1 / r_m)
    ydofs = system.y_dofs()
    assert ydofs.shape == (system.n_nodes,) and np.all(ydofs >= 0)


def test_bench_builds_the_fem_model():
    model = nominal_model(load_config(), "fem")
    assert model.name == "fem" and model.n_modes == 8
