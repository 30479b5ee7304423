"""The crossing guard: continuous checks of a point against a triangle and an edge against an edge
from either side, and cloth thrown through a sphere and through itself ends with no crossing, as
our edge-through-triangle count and ipctk's intersection test (an independent library) see it."""

from __future__ import annotations

import ipctk
import numpy as np
import pytest
import trimesh

from efabric.lab.library import resolve_material
from efabric.physics.collision.ccd import NO_EVENT, edge_edge_times, point_triangle_times
from efabric.physics.collision.checks import crossing_counts
from efabric.physics.collision.guard import CrossingGuard, StillBody
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model

TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
ONE = np.ones(1, dtype=bool)


def _point_time(p0, p1, tri0=TRI, tri1=TRI):
    t, speed = point_triangle_times(np.array([p0]), np.array([p1]), np.array([0]), tri0, tri1,
                                    np.array([[0, 1, 2]]), np.array([0]), np.array([0]), ONE, 1e-9)
    return t[0], speed[0]


@pytest.mark.parametrize("z0, z1, t_hit", [(0.5, -1.5, 0.25), (-0.2, 0.6, 0.25), (0.2, 0.1, None)])
def test_a_point_meets_a_still_triangle_from_either_side_at_the_analytic_time(z0, z1, t_hit):
    t, speed = _point_time([0.2, 0.2, z0], [0.2, 0.2, z1])
    if t_hit is None:
        assert t == NO_EVENT
    else:
        assert t == pytest.approx(t_hit, abs=1e-12) and speed == pytest.approx(abs(z1 - z0))


def test_a_point_beside_the_triangle_or_a_triangle_passing_a_point_is_told_apart():
    assert _point_time([0.8, 0.8, 1.0], [0.8, 0.8, -1.0])[0] == NO_EVENT  # outside the hypotenuse
    # the triangle moves down through a still point at (0.1, 0.1, -0.5): it meets it at t = 0.5
    t, _ = _point_time([0.1, 0.1, -0.5], [0.1, 0.1, -0.5], TRI, TRI - [0.0, 0.0, 1.0])
    assert t == pytest.approx(0.5, abs=1e-12)


def test_edges_that_pass_through_each_other_meet_and_parallel_ones_do_not():
    edges = np.array([[0, 1]])
    still = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])

    def meet(a0, a1):
        t, _ = edge_edge_times(np.array(a0), np.array(a1), edges, still, still, edges, np.array([0]),
                               np.array([0]), ONE, 1e-9)
        return t[0]

    across0 = [[0.0, -1.0, 1.0], [0.0, 1.0, 1.0]]
    assert meet(across0, [[0.0, -1.0, -3.0], [0.0, 1.0, -3.0]]) == pytest.approx(0.25, abs=1e-12)
    beyond0 = [[1.5, -1.0, 1.0], [1.5, 1.0, 1.0]]  # at x = 2 when it reaches z = 0: past the end
    assert meet(beyond0, [[3.5, -1.0, -3.0], [3.5, 1.0, -3.0]]) == NO_EVENT
    assert meet([[-1.0, 0.0, 1.0], [1.0, 0.0, 1.0]], [[-1.0, 0.0, 0.5], [1.0, 0.0, 0.5]]) == NO_EVENT


SPHERE = trimesh.creation.icosphere(3, radius=0.1)
BODY_V, BODY_F = np.asarray(SPHERE.vertices), np.asarray(SPHERE.faces)


def _sheet(size=0.4, cells=16, fixed=None):
    p2, tris = rectangle_mesh(size, size, cells, cells)
    p2 = p2 - size / 2
    return build_cloth_model(p2, tris, resolve_material("cotton-shirting"), fixed=fixed), p2


def _ipc_mesh(model):
    faces = np.concatenate([model.triangles, BODY_F + model.n_vertices]).astype(np.int32)
    x = np.zeros((model.n_vertices + len(BODY_V), 3))
    return ipctk.CollisionMesh(np.asfortranarray(x), ipctk.edges(faces), faces)


def _with_body(x):
    return np.asfortranarray(np.concatenate([x, BODY_V]))


def _crossings(x, model):
    return crossing_counts(x, model.triangles, BODY_V, BODY_F)


def test_cloth_thrown_through_a_sphere_and_itself_ends_without_a_crossing():
    model, p2 = _sheet()
    n = model.n_vertices
    mesh = _ipc_mesh(model)
    body = StillBody(BODY_V, BODY_F)
    rng = np.random.default_rng(1)
    x0 = np.column_stack([p2, np.full(n, 0.105)])  # 5 mm above the sphere's top
    for step in range(5):
        # each vertex down by up to 8 cm and 1 cm sideways: through the sphere and through itself
        x1 = x0.copy()
        x1[:, 2] -= rng.uniform(0.0, 0.08, n)
        x1[:, :2] += rng.normal(scale=0.01, size=(n, 2))
        unguarded = _crossings(x1, model)
        assert min(unguarded["cloth_edges_crossing_body"], unguarded["body_edges_crossing_cloth"],
                   unguarded["cloth_edges_crossing_cloth"]) > 10  # the checks below could fail
        assert ipctk.has_intersections(mesh, _with_body(x1))
        guard = CrossingGuard(body, model, SelfCollider(model, 4e-3))
        v1 = 60.0 * (x1 - x0)
        x, v = guard.end_step(x0, x1, v1, 1.0 / 60.0)
        assert set(_crossings(x, model).values()) == {0}
        assert not ipctk.has_intersections(mesh, _with_body(x))
        if step == 0:  # from a start well apart, ipctk's conservative CCD finds the motion free too
            assert ipctk.is_step_collision_free(mesh, _with_body(x0), _with_body(x))
        # each vertex made a part of its motion, its velocity scaled alike; most moved on
        s = np.linalg.norm(x - x0, axis=1) / np.maximum(np.linalg.norm(x1 - x0, axis=1), 1e-300)
        np.testing.assert_allclose(x, x0 + s[:, None] * (x1 - x0), atol=1e-12)
        np.testing.assert_allclose(v, v1 * s[:, None], atol=1e-9)
        assert 0 < guard.stats["clamped"] < n and guard.stats["unresolved"] == 0
        x0 = x


def test_crossings_a_step_starts_with_are_left_free_and_the_rest_is_still_guarded():
    model, p2 = _sheet()
    n = model.n_vertices
    body = StillBody(BODY_V, BODY_F)
    x0 = np.column_stack([p2, np.full(n, 0.105)])
    x0[:, 2] -= 0.03 * (np.linalg.norm(p2, axis=1) < 0.03)  # a dent pushed into the sphere's top
    started = _crossings(x0, model)
    assert started["cloth_edges_crossing_body"] > 0
    far = np.flatnonzero(np.linalg.norm(p2 - [0.15, 0.15], axis=1) < 0.04)  # beyond the sphere
    x1 = x0.copy()
    x1[:, 2] += 0.01  # the sheet, dent included, lifts off by 1 cm...
    x1[far, 2] -= 0.2  # ...but a far corner patch is thrown 20 cm down, clear of the sphere
    guard = CrossingGuard(body, model)
    x, _ = guard.end_step(x0, x1, x1 - x0, 1.0)
    assert guard.stats["left_free"] > 0
    np.testing.assert_allclose(x, x1)  # nothing met: the dent is free to leave, the patch misses
    # the dent now pushed 1 cm deeper still moves (its vertices are left free)...
    x2 = x0.copy()
    dent = np.linalg.norm(p2, axis=1) < 0.03
    x2[dent, 2] -= 0.01
    # ...while a clean ring well outside it, pushed down into the sphere's side, is held out
    ring = (np.linalg.norm(p2, axis=1) > 0.06) & (np.linalg.norm(p2, axis=1) < 0.08)
    x2[ring, 2] -= 0.08
    x, _ = CrossingGuard(body, model).end_step(x0, x2, x2 - x0, 1.0)
    np.testing.assert_allclose(x[dent], x2[dent])
    assert np.all(x[ring, 2] > x2[ring, 2] + 1e-3)
    after = _crossings(x, model)
    assert after["cloth_edges_crossing_body"] <= started["cloth_edges_crossing_body"] + 12


def test_fixed_vertices_keep_their_prescribed_motion():
    fixed = np.zeros(17 * 17, dtype=bool)
    fixed[:17] = True  # one edge row clamped
    model, p2 = _sheet(fixed=fixed)
    n = model.n_vertices
    x0 = np.column_stack([p2, np.full(n, 0.105)])
    x1 = x0 - [0.0, 0.0, 0.05]
    x, _ = CrossingGuard(StillBody(BODY_V, BODY_F), model).end_step(x0, x1, x1 - x0, 1.0)
    np.testing.assert_allclose(x[fixed], x1[fixed])
    assert _crossings(x, model)["cloth_edges_crossing_body"] == 0
