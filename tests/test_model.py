"""ClothModel construction: topology, lumped masses, material frames."""

import numpy as np
import pytest

from efabric.errors import MaterialError, PatternError
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material, PiecewiseLinearCurve
from efabric.physics.model import build_cloth_model, mesh_topology


def cotton(**kw):
    base = dict(
        name="test", areal_density=0.2, thickness=3e-4, stretch_warp=1000.0, stretch_weft=800.0,
        shear=50.0, poisson_warp_weft=0.3, bending_warp=1e-6, bending_weft=8e-7, bending_bias=9e-7,
    )
    base.update(kw)
    return Material(**base)


def test_grid_topology_counts_follow_euler():
    nx, ny = 7, 4
    verts, tris = rectangle_mesh(1.0, 0.5, nx, ny)
    edges, edge_tris, hinges, _ = mesh_topology(tris)
    n, m = len(verts), len(tris)
    assert m == 2 * nx * ny
    assert len(edges) == n + m - 1  # Euler: V - E + F = 1 for a disc
    boundary = np.sum(edge_tris[:, 1] < 0)
    assert boundary == 2 * (nx + ny)
    assert len(hinges) == len(edges) - boundary
    # the two opposite vertices of every hinge are not on its edge
    assert np.all(hinges[:, 2] != hinges[:, 0]) and np.all(hinges[:, 3] != hinges[:, 1])


def test_mass_is_density_times_area_and_frames_rotate():
    verts, tris = rectangle_mesh(0.4, 0.3, 4, 3)
    model = build_cloth_model(verts, tris, cotton(), warp=(0.0, 1.0))
    assert model.mass.sum() == pytest.approx(0.2 * 0.12, rel=1e-12)
    assert np.all(model.rest_areas() > 0)
    assert model.rest_areas().sum() == pytest.approx(0.12, rel=1e-12)
    # warp along +y: the rest u coordinate of each corner equals its y coordinate
    assert np.allclose(model.rest_tri_uv[..., 0], verts[model.triangles][..., 1])


def test_non_manifold_and_degenerate_meshes_are_refused():
    with pytest.raises(PatternError):
        mesh_topology(np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]]))
    with pytest.raises(PatternError):
        build_cloth_model(np.array([[0, 0], [1, 0], [2, 0.0]]), [[0, 1, 2]], cotton())


def test_material_checks_and_direction_law():
    with pytest.raises(MaterialError):
        cotton(shear=-1.0)
    m = cotton(bending_warp=2e-6, bending_weft=1e-6, bending_bias=1.2e-6)
    assert m.bending_rigidity(0.0) == pytest.approx(2e-6)
    assert m.bending_rigidity(np.pi / 2) == pytest.approx(1e-6)
    assert m.bending_rigidity(np.pi / 4) == pytest.approx(1.2e-6)
    q = m.plane_stress_matrix()
    assert np.allclose(q, q.T)
    assert np.allclose(np.linalg.inv(q)[0, 1], -0.3 / 1000.0)


def test_piecewise_curve_extrapolates_end_slopes():
    c = PiecewiseLinearCurve((0.0, 0.01, 0.02), (0.0, 1.0, 5.0))
    assert c.value(0.015) == pytest.approx(3.0)
    assert c.value(0.03) == pytest.approx(9.0)
    assert c.value(-0.01) == pytest.approx(-1.0)
    assert c.slope(0.005) == pytest.approx(100.0)
    assert c.slope(0.025) == pytest.approx(400.0)
