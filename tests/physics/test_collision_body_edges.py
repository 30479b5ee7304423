"""Cloth edges against body edges: a cloth edge cut by a box's ridge, both its ends outside the box."""

import numpy as np
import pytest
import trimesh

from efabric.physics.collision.body_edges import BodyEdgeRepulsion
from efabric.physics.collision.checks import edge_triangle_crossings

H = 4e-3  # contact thickness, m
# a 10 cm box; its top front ridge runs along x at y = 0, z = 0.1, outward normal (0, -1, 1)/sqrt 2
BOX = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
BODY_V, BODY_F = np.asarray(BOX.vertices) + 0.05, np.asarray(BOX.faces)
RIDGE_N = np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)
# vertex 0 above the top face, vertex 1 before the front face: the edge between them cuts the ridge
# 6.4 mm deep; vertex 2 off to the side, in front and above
CLOTH = np.array([[0.05, 0.01, 0.101], [0.05, -0.001, 0.09], [0.2, -0.05, 0.15]])
TRIS = np.array([[0, 1, 2]])
MASS = np.full(3, 1e-3)


def _repulsion(x=CLOTH):
    term = BodyEdgeRepulsion(BODY_V, BODY_F, TRIS, MASS, thickness=H)
    term.begin_step(x, np.zeros_like(x), 1e-2, None)
    return term


def _crossings(x):
    return len(edge_triangle_crossings(x, np.array([[0, 1]]), BODY_V, BODY_F))


def test_a_cloth_edge_through_a_ridge_is_pushed_out_along_the_ridge_normal():
    assert _crossings(CLOTH) == 2  # in through the top face, out through the front: what a check sees
    for v in CLOTH[:2]:  # neither end is inside, so vertex-triangle contact cannot see it
        assert not BOX.contains([v - 0.05])[0]
    term = _repulsion()
    edge, w, n, base = term._pairs
    k = [tuple(term.edges[e]) for e in edge].index((0, 1))
    np.testing.assert_allclose(n[k], RIDGE_N, atol=1e-12)
    depth = 0.009 / np.sqrt(2.0)  # the segment's distance from the ridge line, in the y-z plane
    assert w[k] @ CLOTH[:2] @ n[k] - base[k] == pytest.approx(-depth, rel=1e-9)
    f = term.evaluate(CLOTH, np.zeros_like(CLOTH), 0.0).forces
    assert np.all(f[:2] @ RIDGE_N > 0.5 * term.stiffness * (H + depth) * w[k])
    # moved out along the ridge normal to its rest height, the cloth crosses nothing and feels nothing
    moved = CLOTH + (H + depth) * RIDGE_N
    assert _crossings(moved) == 0
    np.testing.assert_allclose(term.evaluate(moved, np.zeros_like(moved), 0.0).forces, 0.0, atol=1e-12)


def test_the_jacobian_is_the_derivative_of_the_forces_and_the_forces_of_the_energy():
    term = _repulsion()
    x = CLOTH + 1e-4 * np.random.default_rng(3).standard_normal(CLOTH.shape)
    r = term.evaluate(x, np.zeros_like(x), 0.0, jacobian=True)
    K = r.dfdx.toarray()
    eps = 1e-7
    for i in range(9):
        dx = np.zeros(9)
        dx[i] = eps
        plus = term.evaluate(x + dx.reshape(3, 3), np.zeros_like(x), 0.0)
        minus = term.evaluate(x - dx.reshape(3, 3), np.zeros_like(x), 0.0)
        numeric = (plus.forces - minus.forces).ravel() / (2 * eps)
        np.testing.assert_allclose(numeric, K[:, i], atol=1e-6 * abs(K).max())
        assert (plus.energy - minus.energy) / (2 * eps) == pytest.approx(-r.forces.ravel()[i], abs=1e-6)


def test_only_edges_that_a_ridge_cuts_and_that_cross_it_make_pairs():
    far = CLOTH + np.array([0.0, -0.05, 0.05])
    assert len(_repulsion(far)._pairs[0]) == 0
    # the cut edge lifted to half a thickness over the ridge: resting contact, the vertex terms' case
    above = CLOTH + (0.009 / np.sqrt(2.0) + 0.5 * H) * RIDGE_N
    assert _crossings(above) == 0 and len(_repulsion(above)._pairs[0]) == 0
    # along the ridge, 1 mm under it: parallel, also left to the vertex terms (its ends are inside)
    along = np.array([[0.02, 0.0007, 0.0993], [0.08, 0.0007, 0.0993], [0.05, -0.05, 0.15]])
    pairs = _repulsion(along)
    assert all(tuple(pairs.edges[e]) != (0, 1) for e in pairs._pairs[0])
