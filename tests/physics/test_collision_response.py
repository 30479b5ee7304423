"""BodyCollider response: positions outside the thickness, inelastic normal velocity, friction,
the seam variant, sticky belt points and fixed vertices (single steps, exact expectations)."""

from __future__ import annotations

import numpy as np
import trimesh

from efabric.physics.collision.body import BodyCollider, tangential_keep_magnitude
from efabric.physics.constraints import VertexConstraints

DT = 1.0 / 60.0
G = 9.81


def plane_body():
    """A large flat box whose top face is z = 0."""
    box = trimesh.creation.box(extents=(4.0, 4.0, 1.0))
    return np.array(box.vertices) - [0, 0, 0.5], np.array(box.faces)


def test_fast_vertex_is_stopped_on_the_surface_with_coulomb_friction():
    v, f = plane_body()
    col = BodyCollider(v, f, thickness=4e-3, friction=0.01)
    x0 = np.array([[0.0, 0.0, 0.2]])
    vel = np.array([[1.0, 0.0, -18.0]])
    col.begin_step(x0, vel, DT, VertexConstraints.free(1))
    x, out = col.end_step(x0, x0 + DT * vel, vel, DT)
    assert np.isclose(x[0, 2], 4e-3)  # on the surface plus the thickness, not 10 cm below it
    assert abs(out[0, 2]) < 1e-12  # inelastic: the normal velocity is gone
    assert np.isclose(out[0, 0], 1.0 - 0.01 * (18.0 + G * DT))  # |dv_t| = mu |dv_n| (+ weight)
    assert col.stats["ccd_hits"] == 1


def test_friction_stops_slow_sliding_and_never_reverses_it():
    v, f = plane_body()
    col = BodyCollider(v, f, thickness=4e-3, friction=0.5)
    x0 = np.array([[0.0, 0.0, 3e-3]])  # inside the thickness band
    vel = np.array([[0.02, 0.0, 0.0]])
    cons = VertexConstraints.free(1)
    col.begin_step(x0, vel, DT, cons)
    assert np.allclose(cons.filter(np.array([[1.0, 2.0, 3.0]])), [[1.0, 2.0, 0.0]])  # sliding
    x, out = col.end_step(x0, x0 + DT * vel, vel, DT)
    assert np.isclose(x[0, 2], 4e-3)
    assert np.allclose(out, 0.0)  # 0.5 * g * dt = 0.08 m/s > 0.02 m/s: static friction holds


def test_seam_particle_keeps_its_speed_tangentially():
    v, f = plane_body()
    col = BodyCollider(v, f, thickness=4e-3, friction=0.3)
    col.mark_seam(np.array([0]))
    x0 = np.array([[0.0, 0.0, 0.05], [0.1, 0.0, 0.05]])
    vel = np.array([[3.0, 0.0, -4.0], [3.0, 0.0, -4.0]])
    col.begin_step(x0, vel, DT, VertexConstraints.free(2))
    _, out = col.end_step(x0, x0 + DT * vel, vel, DT)
    assert np.allclose(out[0], [5.0, 0.0, 0.0])  # |v| = 5 kept, along the surface (paper 3.2.2)
    assert out[1, 0] < 3.0 and abs(out[1, 2]) < 1e-12  # an ordinary particle loses speed
    assert np.allclose(tangential_keep_magnitude(np.array([[0.0, 0.0, -2.0]]), np.array([[0.0, 0, 1]])), 0)


def test_sticky_points_stay_and_fixed_vertices_are_untouched():
    v, f = plane_body()
    col = BodyCollider(v, f, thickness=4e-3, friction=0.0, fixed=np.array([False, False, True]))
    col.mark_sticky(np.array([0]))
    x = np.array([[0.0, 0.0, 0.01], [0.2, 0.0, 0.01], [0.4, 0.0, 0.01]])
    vel = np.array([[0.5, 0.0, -1.0]] * 3)
    x, out = col.end_step(x, x + DT * vel, vel, DT)
    assert np.allclose(out[0], 0.0) and np.allclose(out[1], [0.5, 0.0, 0.0])
    assert np.allclose(x[2], [0.4 + 0.5 * DT, 0.0, 0.01 - DT])  # fixed: passes through unchanged
    for _ in range(3):
        cons = VertexConstraints.free(3)
        col.begin_step(x, out, DT, cons)
        assert np.allclose(cons.projection[0], 0.0)  # the stuck point is held
        pull = out + [[2.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]  # something tries to move it
        stay = x[0].copy()
        x, out = col.end_step(x, x + DT * pull, pull, DT)
        assert np.allclose(x[0], stay) and np.allclose(out[0], 0.0)


def test_moving_body_carries_a_point_it_sweeps_over():
    v, f = plane_body()
    col = BodyCollider(v, f, thickness=4e-3, friction=0.0)
    x0 = np.array([[0.0, 0.0, 0.05]])
    vel = np.zeros((1, 3))
    col.move_to(v + [0.0, 0.0, 0.2])  # the top rises 0.2 m in one step, past the point
    col.begin_step(x0, vel, DT, VertexConstraints.free(1))
    x, out = col.end_step(x0, x0.copy(), vel, DT)
    assert np.isclose(x[0, 2], 0.2 + 4e-3)
    assert np.isclose(out[0, 2], 0.2 / DT)  # leaves with the body's normal velocity


def test_stuck_points_survive_renumbering_after_a_seam_merge():
    v, f = plane_body()
    old = BodyCollider(v, f, thickness=4e-3, friction=0.0)
    old.mark_sticky(np.array([0, 1, 2]))
    x = np.array([[0.1, 0.2, 0.002], [0.5, 0.5, 0.3], [-0.3, 0.1, 0.003]])
    old.begin_step(x, np.zeros_like(x), DT, VertexConstraints.free(3))
    assert list(old.stuck_tri >= 0) == [True, False, True]
    new = BodyCollider(v, f, thickness=4e-3, friction=0.0)
    survivor = np.array([0, 1, 1])  # vertex 2 merged into vertex 1
    new.renumber_stuck(old, survivor)
    assert new.stuck_tri[0] == old.stuck_tri[0] and new.stuck_tri[1] == old.stuck_tri[2]
    assert np.array_equal(new.stuck_bary[1], old.stuck_bary[2])
    # the stuck point is held where it touched: the body point under it plus the thickness
    x1, _ = new.end_step(x[:2], x[:2] + [0.0, 0.0, 0.5], np.zeros((2, 3)), DT)
    assert np.allclose(x1[1], [-0.3, 0.1, 0.004], atol=1e-9)


def test_project_out_moves_inside_and_too_close_points_to_the_thickness():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.2)
    col = BodyCollider(np.array(sphere.vertices), np.array(sphere.faces), thickness=4e-3)
    rng = np.random.default_rng(3)
    u = rng.normal(size=(200, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = rng.uniform(0.12, 0.26, 200)  # deep inside (8 cm) to well outside
    moved_to, moved = col.project_out(u * r[:, None])
    radius = np.linalg.norm(moved_to, axis=1)
    # the faceted sphere's surface lies between its inscribed and circumscribed radii
    assert np.all(radius[moved] > 0.2 * np.cos(np.radians(4.0)) + 0.99 * 4e-3)
    assert np.all(moved[r < 0.2 * np.cos(np.radians(4.0)) + 4e-3]) and not moved[r > 0.2 + 4e-3].any()
    np.testing.assert_allclose(moved_to[~moved], (u * r[:, None])[~moved])  # the others stay
    # along the outward normal: the direction from the centre is kept
    np.testing.assert_allclose(moved_to[moved] / radius[moved, None], u[moved], atol=0.05)


def test_a_point_that_began_inside_comes_out_however_deep_it_went():
    v, f = plane_body()
    col = BodyCollider(v, f, thickness=4e-3, friction=0.3)
    x0 = np.array([[0.0, 0.0, -2e-3], [0.5, 0.0, -2e-3]])  # inside, within the contact band
    vel = np.array([[0.0, 0.0, -0.9], [0.0, 0.0, 0.0]])  # the first goes 15 mm deeper in the step
    col.begin_step(x0, vel, DT, VertexConstraints.free(2))
    x, out = col.end_step(x0, x0 + DT * vel, vel, DT)
    assert np.allclose(x[:, 2], 4e-3)  # both on the surface plus the thickness
    assert out[0, 2] >= 0.0  # no longer moving into the body
