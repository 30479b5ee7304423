"""Cloth simulated with the implicit solver at dt = 1/60 s against bodies: rest without
penetration (checked by winding number and signed distance), no tunnelling of a fast body."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from efabric.lab.library import resolve_material
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import count_inside
from efabric.physics.constraints import VertexConstraints
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model

implicit = pytest.importorskip("efabric.physics.solvers.implicit")

DT = 1.0 / 60.0
THICK = 4e-3


def sheet(size, cells, z, friction=0.5):
    from efabric.physics.forces.bending import BendingForce
    from efabric.physics.forces.loads import Gravity, MassDamping
    from efabric.physics.forces.membrane import MembraneForce

    p2, tris = rectangle_mesh(size, size, cells, cells)
    p2 = p2 - size / 2
    model = build_cloth_model(p2, tris, resolve_material("cotton-shirting"))
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model),
              MassDamping(model, 1.0)]
    solver = implicit.BackwardEuler(model, forces, max_newton=30)
    return model, solver, model.state(np.column_stack([p2, np.full(len(p2), z)]))


def run(solver, state, collider, steps, body):
    worst, inside = np.inf, 0
    for _ in range(steps):
        state = solver.advance(state, DT, None, collider)
        d, _ = collider.signed_distance(state.x)
        worst = min(worst, float(d.min()))
        inside = max(inside, count_inside(state.x, *body))
    return state, worst, inside


def test_sheet_comes_to_rest_on_a_box_without_penetration():
    box = trimesh.creation.box(extents=(0.3, 0.3, 0.2))
    body = (np.array(box.vertices), np.array(box.faces))
    col = BodyCollider(*body, thickness=THICK, friction=0.5)
    _, solver, state = sheet(0.4, 8, 0.13)
    state, worst, inside = run(solver, state, col, 60, body)
    assert inside == 0
    assert worst > 0.99 * THICK
    speed = np.linalg.norm(state.v, axis=1)
    top = np.abs(state.x[:, :2]).max(axis=1) < 0.14
    assert speed[top].max() < 1e-3  # the part lying on the top is still: no jitter
    assert np.allclose(state.x[top, 2], 0.1 + THICK, atol=2e-4)


def test_sheet_draped_on_a_sphere_without_penetration():
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.15)
    body = (np.array(s.vertices), np.array(s.faces))
    col = BodyCollider(*body, thickness=THICK, friction=0.5)
    _, solver, state = sheet(0.3, 10, 0.16)
    state, worst, inside = run(solver, state, col, 45, body)
    assert inside == 0
    assert worst > 0.99 * THICK
    centre = np.argmin(np.linalg.norm(state.x[:, :2], axis=1))
    assert abs(state.x[centre, 2] - (0.15 + THICK)) < 2e-3  # resting on the pole


def test_fast_sphere_does_not_tunnel_through_a_sheet():
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.08)
    v0 = np.array(s.vertices) - [0.0, 0.0, 0.2]
    col = BodyCollider(v0, s.faces, thickness=THICK, friction=0.3, gravity=(0.0, 0.0, 0.0))
    _, solver, state = sheet(0.4, 10, 0.0)
    speed = 1.5  # 2.5 cm per step: 6 thicknesses, far beyond the proximity band
    for k in range(8):
        col.move_to(v0 + [0.0, 0.0, speed * DT * (k + 1)])
        state = solver.advance(state, DT, None, col)
        assert count_inside(state.x, col.vertices, col.tris) == 0
    assert col.stats["ccd_hits"] > 0
    d, _ = col.signed_distance(state.x)
    assert d.min() > 0.99 * THICK
    top = col.vertices[:, 2].max()
    # carried up on the pole, not left behind (tunnelling would leave it 0.2 m below); it slides a
    # few mm on the coarse pole (friction 0.3), so the band is 5 mm
    assert abs(state.x[:, 2].max() - (top + THICK)) < 5e-3



@pytest.mark.parametrize(("normal_speed", "held"),
                         [(-1e-3, True), (-1e-15, True), (0.0, True), (1e-15, True), (1e-3, False)])
def test_resting_contact_on_a_moving_body_is_held_whatever_the_round_off(normal_speed, held):
    # the response leaves a stopped contact at zero normal speed but for round-off, whose sign
    # changed with the linear solver's build (cvxopt 1.3.3 wheels) and decided whether the fast
    # sphere above carried the sheet or Newton diverged: only a clearly separating vertex goes free
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.08)
    col = BodyCollider(s.vertices, s.faces, thickness=THICK, friction=0.3, gravity=(0.0, 0.0, 0.0))
    col.move_to(np.array(s.vertices) + [0.0, 0.0, 1.5 * DT])
    k = int(np.argmax(col._normals[0][:, 2]))
    n = col._normals[0][k]
    x = s.vertices[s.faces[k]].mean(axis=0, keepdims=True) + THICK * n
    cons = VertexConstraints.free(1)
    col.begin_step(x, np.array([[0.0, 0.0, 1.5]]) + normal_speed * n, DT, cons)
    assert np.allclose(cons.projection[0], np.eye(3) - np.outer(n, n)) == held


@pytest.mark.parametrize(("normal_speed", "held"),
                         [(-1e-3, True), (-1e-15, True), (0.0, False), (1e-3, False)])
def test_on_a_still_body_only_an_approaching_contact_is_held_without_gravity(normal_speed, held):
    # nothing presses a resting contact on a still body (no gravity here): cloth free to leave is
    # not held, as in the dressing of the bundled garments
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.08)
    col = BodyCollider(s.vertices, s.faces, thickness=THICK, friction=0.3, gravity=(0.0, 0.0, 0.0))
    k = int(np.argmax(col._normals[0][:, 2]))
    n = col._normals[0][k]
    x = s.vertices[s.faces[k]].mean(axis=0, keepdims=True) + THICK * n
    cons = VertexConstraints.free(1)
    col.begin_step(x, normal_speed * n[None, :], DT, cons)
    assert np.allclose(cons.projection[0], np.eye(3) - np.outer(n, n)) == held
