"""Body vertices against cloth triangles: the penalty is the gradient of its energy, and a coarse
sheet draped on a finer sphere is not pierced by the sphere's vertices and edges (it is without)."""

from __future__ import annotations

import numpy as np
import trimesh

from efabric.lab.library import resolve_material
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.body_faces import BodyFaceRepulsion
from efabric.physics.collision.checks import crossing_counts
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.forces.cloth import cloth_forces
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model
from efabric.physics.solvers import BackwardEuler

THICK = 4e-3


def _sphere():
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.08)  # 1.3 cm edges
    return np.array(s.vertices), np.array(s.faces)


def test_force_and_jacobian_are_derivatives_of_the_energy():
    bv, bf = _sphere()
    v2, tris = rectangle_mesh(0.1, 0.1, 3, 3)
    rng = np.random.default_rng(0)
    x = np.column_stack([v2 - 0.05, np.full(len(v2), 0.079)]) + 1e-3 * rng.normal(size=(len(v2), 3))
    term = BodyFaceRepulsion(bv, bf, tris, np.full(len(x), 1e-3), THICK)
    term.begin_step(x, 0 * x, 0.01, None)
    r = term.evaluate(x, 0 * x, 0.0, True)
    assert len(term._pairs[0]) > 5 and r.energy > 0
    eps = 1e-7
    grad = np.zeros(x.size)
    jac = np.zeros((x.size, x.size))
    for i in range(x.size):
        d = np.zeros(x.size)
        d[i] = eps
        up = term.evaluate(x + d.reshape(x.shape), 0 * x, 0.0)
        down = term.evaluate(x - d.reshape(x.shape), 0 * x, 0.0)
        grad[i] = -(up.energy - down.energy) / (2 * eps)
        jac[:, i] = (up.forces - down.forces).ravel() / (2 * eps)
    assert np.abs(grad - r.forces.ravel()).max() < 1e-6 * np.abs(r.forces).max()
    assert np.abs(jac - r.dfdx.toarray()).max() < 1e-6 * np.abs(jac).max()


def _drape(two_way: bool) -> dict:
    bv, bf = _sphere()
    p2, tris = rectangle_mesh(0.3, 0.3, 6, 6)  # 5 cm cells over a sphere of radius 8 cm
    model = build_cloth_model(p2 - 0.15, tris, resolve_material("cotton-shirting"))
    forces = cloth_forces(model, BackwardEuler.jacobian, damping=1.0)
    handlers = [BodyCollider(bv, bf, thickness=THICK, friction=0.5)]
    if two_way:
        faces = BodyFaceRepulsion(bv, bf, model.triangles, model.mass, THICK)
        forces.append(faces)
        handlers.insert(0, faces)
    solver = BackwardEuler(model, forces, max_newton=30)
    state = model.state(np.column_stack([p2 - 0.15, np.full(len(p2), 0.09)]))
    contacts = CollisionSet(handlers)
    for _ in range(45):
        state = solver.advance(state, 1 / 60, None, contacts)
    return crossing_counts(state.x, model.triangles, bv, bf)


def test_a_coarse_sheet_on_a_fine_sphere_is_not_pierced_with_two_way_contact():
    one_way = _drape(False)
    assert one_way["cloth_vertices_inside_body"] == 0 and one_way["body_edges_crossing_cloth"] > 0
    two_way = _drape(True)
    # the body's crossings only: this sheet has no self-collision, and whether its free corners fold
    # through each other over the sphere turned on round-off (0 or 4 with numpy 2.4 / scipy 1.17)
    del two_way["cloth_edges_crossing_cloth"]
    assert two_way == {"cloth_edges_crossing_body": 0, "body_edges_crossing_cloth": 0,
                       "cloth_vertices_inside_body": 0}


def test_a_term_for_another_cloth_acts_as_one_built_for_it():
    # after a merge the dressing rebuilds its model and keeps what it built from the still body
    from efabric.physics.collision.body_edges import BodyEdgeRepulsion

    s = trimesh.creation.icosphere(subdivisions=1, radius=0.08)  # faces 20 degrees apart: ridges
    bv, bf = np.array(s.vertices), np.array(s.faces)
    v2, tris = rectangle_mesh(0.1, 0.1, 3, 3)
    x = np.column_stack([v2 - 0.05, np.full(len(v2), 0.065)])  # through the sphere's top
    other = tris[::-1, ::-1].copy()  # the same sheet, its triangles listed and wound the other way
    mass = np.linspace(1e-3, 2e-3, len(x))
    for cls in (BodyFaceRepulsion, BodyEdgeRepulsion):
        first = cls(bv, bf, tris, np.full(len(x), 1e-3), THICK)
        shared, fresh = first.for_cloth(other, mass), cls(bv, bf, other, mass, THICK)
        for term in (first, shared, fresh):
            term.begin_step(x, 0 * x, 0.01, None)
        a, b = shared.evaluate(x, 0 * x, 0.0, True), fresh.evaluate(x, 0 * x, 0.0, True)
        assert b.energy > 0 and shared.stiffness == fresh.stiffness != first.stiffness
        np.testing.assert_array_equal(a.forces, b.forces)
        assert (a.dfdx != b.dfdx).nnz == 0
        assert np.array_equal(first.elements, cls.cloth_elements(tris))  # the first is left as it was


def test_a_body_collider_for_another_cloth_starts_with_no_belt_or_seam():
    bv, bf = _sphere()
    first = BodyCollider(bv, bf, thickness=THICK)
    first.mark_sticky(np.array([0, 3]))
    first.mark_seam(np.array([1]))
    second = first.for_cloth(np.array([True, False]))
    assert len(second.sticky) == 0 and len(second.seam) == 0 and second._hash is first._hash
    second.mark_sticky(np.array([1]))
    assert first.sticky.tolist() == [True, False, False, True] and second.sticky.tolist() == [False, True]
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.2]])  # the first point inside the sphere
    assert np.array_equal(second.project_out(x)[0], first.project_out(x)[0])
