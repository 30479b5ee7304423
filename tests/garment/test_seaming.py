"""Seam springs and particle merging rebuild one cloth from two pieces."""

import numpy as np
import pytest

from efabric.garment.seaming import SeamSprings, merge_pairs, seam_gaps
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model, mesh_topology

MAT = Material(
    name="m", areal_density=0.2, thickness=3e-4, stretch_warp=1000.0, stretch_weft=1000.0,
    shear=50.0, poisson_warp_weft=0.3, bending_warp=1e-6, bending_weft=1e-6, bending_bias=1e-6,
)


def two_pieces(nx=3, ny=4):
    """Two 0.3 x 0.4 rectangles side by side whose touching edges are separate vertices."""
    v, t = rectangle_mesh(0.3, 0.4, nx, ny)
    v2 = v + [0.3, 0.0]
    verts = np.vstack([v, v2])
    tris = np.vstack([t, t + len(v)])
    left_edge_of_b = len(v) + np.flatnonzero(np.isclose(v2[:, 0], 0.3))
    right_edge_of_a = np.flatnonzero(np.isclose(v[:, 0], 0.3))
    pairs = np.column_stack([right_edge_of_a, left_edge_of_b])
    return verts, tris, pairs


def test_merging_gives_the_topology_of_one_sheet_and_conserves_mass_and_momentum():
    verts, tris, pairs = two_pieces()
    model = build_cloth_model(verts, tris, MAT)
    x = np.column_stack([verts, np.zeros(len(verts))])
    rng = np.random.default_rng(1)
    v = rng.normal(size=x.shape)
    result = merge_pairs(model, x, v, pairs, np.ones(len(pairs), dtype=bool))
    merged = result.model
    assert merged.n_vertices == len(verts) - len(pairs)
    assert merged.mass.sum() == pytest.approx(model.mass.sum(), rel=1e-14)
    assert np.allclose((merged.mass[:, None] * result.v).sum(0), (model.mass[:, None] * v).sum(0))
    # hinges now cross the seam: same count as a single 6 x 4 sheet
    _, t_single = rectangle_mesh(0.6, 0.4, 6, 4)
    _, _, hinges_single, _ = mesh_topology(t_single)
    assert len(merged.hinges) == len(hinges_single)
    # every original vertex maps to a survivor at its own (unchanged) position
    assert np.allclose(result.x[result.survivor], x)
    assert len(result.remaining_pairs) == 0


def test_partial_merge_keeps_remaining_pairs_renumbered():
    verts, tris, pairs = two_pieces()
    model = build_cloth_model(verts, tris, MAT)
    x = np.column_stack([verts, np.zeros(len(verts))])
    x[pairs[2:, 1], 1] += 0.01  # pull some partners apart
    mask = seam_gaps(x, pairs) < 1e-3
    result = merge_pairs(model, x, np.zeros_like(x), pairs, mask)
    assert len(result.remaining_pairs) == int((~mask).sum())
    assert np.allclose(seam_gaps(result.x, result.remaining_pairs), 0.01)


def test_seam_springs_pull_pairs_together_with_exact_jacobian():
    pairs = np.array([[0, 2], [1, 3]])
    springs = SeamSprings(4, pairs, stiffness=5.0, damping=0.5)
    rng = np.random.default_rng(0)
    x, v = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    r = springs.evaluate(x, v, 0.0, jacobian=True)
    assert np.allclose(r.forces.sum(axis=0), 0.0)
    assert np.allclose(r.forces[0], -5.0 * (x[0] - x[2]) - 0.5 * (v[0] - v[2]))
    dx = 1e-6 * rng.normal(size=(4, 3))
    r2 = springs.evaluate(x + dx, v, 0.0)
    assert np.allclose(r2.forces - r.forces, (r.dfdx @ dx.ravel()).reshape(4, 3), atol=1e-12)
    dv = 1e-6 * rng.normal(size=(4, 3))
    r3 = springs.evaluate(x, v + dv, 0.0)
    assert np.allclose(r3.forces - r.forces, (r.dfdv @ dv.ravel()).reshape(4, 3), atol=1e-12)


def test_saturated_seam_springs_pull_with_constant_force_and_exact_jacobian():
    pairs = np.array([[0, 2], [1, 3]])
    springs = SeamSprings(4, pairs, stiffness=5.0, reach=0.02)
    rng = np.random.default_rng(3)
    x = rng.normal(size=(4, 3))
    r = springs.evaluate(x, np.zeros_like(x), 0.0, jacobian=True)
    assert np.allclose(np.linalg.norm(r.forces[:2], axis=1), 5.0 * 0.02)
    dx = 1e-7 * rng.normal(size=(4, 3))
    r2 = springs.evaluate(x + dx, np.zeros_like(x), 0.0)
    assert np.allclose(r2.forces - r.forces, (r.dfdx @ dx.ravel()).reshape(4, 3), atol=1e-12)
    # energy is the potential of the forces
    e2 = springs.evaluate(x + dx, np.zeros_like(x), 0.0).energy
    assert e2 - r.energy == pytest.approx(-np.sum(r.forces * dx), rel=1e-4)
