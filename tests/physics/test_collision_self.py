"""Self-collision: the repulsion's Jacobian against finite differences, a vertex thrown through
a sheet is stopped by CCD impulses, and two sheets dropped on a box stay layered."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from efabric.lab.library import resolve_material
from efabric.physics.collision.body import BodyCollider
from efabric.physics.collision.checks import count_intersecting_triangle_pairs
from efabric.physics.collision.combined import CollisionSet
from efabric.physics.collision.self_collision import SelfCollider
from efabric.physics.grid import rectangle_mesh
from efabric.physics.model import build_cloth_model

DT = 1.0 / 60.0
THICK = 4e-3


def two_sheets(size=0.3, cells=6, gap=0.02):
    p2, tris = rectangle_mesh(size, size, cells, cells)
    p2 = p2 - size / 2
    n = len(p2)
    model = build_cloth_model(np.concatenate([p2, p2]), np.concatenate([tris, tris + n]),
                              resolve_material("cotton-shirting"), piece=np.repeat([0, 1], n),
                              piece_names=("lower", "upper"))
    x = np.concatenate([np.column_stack([p2, np.zeros(n)]), np.column_stack([p2, np.full(n, gap)])])
    return model, x, n


def test_repulsion_jacobian_matches_finite_differences():
    model, x, n = two_sheets(gap=0.0025)
    rng = np.random.default_rng(3)
    x = x + rng.normal(scale=2e-4, size=x.shape)
    col = SelfCollider(model, thickness=THICK, stiffness=50.0)
    col.begin_step(x, np.zeros_like(x), DT, None)
    r = col.evaluate(x, np.zeros_like(x), 0.0, jacobian=True)
    assert col.stats["pairs"] > col.stats["edge_pairs"] > 0 and np.abs(r.forces).max() > 0
    # upper sheet pushed up, lower pushed down; momentum is conserved
    assert r.forces[n:, 2].sum() > 0 > r.forces[:n, 2].sum()
    assert np.allclose(r.forces.sum(axis=0), 0.0, atol=1e-12)
    dx = rng.normal(scale=1e-7, size=x.shape)
    rest = np.zeros_like(x)
    df = col.evaluate(x + dx, rest, 0.0).forces - col.evaluate(x - dx, rest, 0.0).forces
    assert np.allclose(df.ravel(), 2 * (r.dfdx @ dx.ravel()), rtol=1e-6, atol=1e-12)


def test_ccd_impulses_stop_a_vertex_thrown_through_a_sheet():
    p2, tris = rectangle_mesh(0.2, 0.2, 4, 4)
    p2 = p2 - 0.1
    k = len(p2)
    verts2d = np.concatenate([p2, [[0.01, 0.013], [0.02, 0.013], [0.01, 0.023]]])
    model = build_cloth_model(verts2d, np.concatenate([tris, [[k, k + 1, k + 2]]]),
                              resolve_material("cotton-shirting"))
    x0 = np.concatenate([np.column_stack([p2, np.zeros(k)]),
                         [[0.01, 0.013, 0.05], [0.02, 0.013, 0.05], [0.01, 0.023, 0.05]]])
    v = np.zeros_like(x0)
    v[k:, 2] = -6.0  # 10 cm per step: a small patch thrown through the sheet
    col = SelfCollider(model, thickness=THICK)
    x1, v1 = col.end_step(x0, x0 + DT * v, v, DT)
    assert col.stats["unresolved"] == 0 and col.stats["impulses"] > 0
    assert np.all(x1[k:, 2] > x1[:k, 2].max() - 1e-9)  # still above the sheet
    assert np.allclose((v1 * model.mass[:, None]).sum(axis=0), (v * model.mass[:, None]).sum(axis=0))


def test_two_sheets_dropped_on_a_box_stay_layered():
    implicit = pytest.importorskip("efabric.physics.solvers.implicit")
    from efabric.physics.forces.bending import BendingForce
    from efabric.physics.forces.loads import Gravity, MassDamping
    from efabric.physics.forces.membrane import MembraneForce

    model, x, n = two_sheets(size=0.2, cells=8, gap=0.03)
    box = trimesh.creation.box(extents=(0.25, 0.25, 0.2))
    x[:, 2] += 0.12
    body = BodyCollider(np.array(box.vertices), np.array(box.faces), thickness=THICK, friction=0.5)
    self_col = SelfCollider(model, thickness=THICK)
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model),
              MassDamping(model, 1.0), self_col]
    solver = implicit.BackwardEuler(model, forces, max_newton=30)
    state = model.state(x)
    for _ in range(45):
        state = solver.advance(state, DT, None, CollisionSet([self_col, body]))
        assert count_intersecting_triangle_pairs(state.x, model.triangles) == 0
    gap = state.x[n:, 2] - state.x[:n, 2]  # same grid positions in both sheets
    assert np.all(gap > 0.9 * THICK)
    assert np.allclose(state.x[:n, 2], 0.1 + THICK, atol=1e-4)  # the lower one lies on the box
    assert np.linalg.norm(state.v, axis=1).max() < 1e-3  # both at rest, no jitter


def test_edge_edge_crossing_is_stopped():
    # two triangles in crossing planes: only an edge of each meets the other's edge, no vertex
    # passes through a face, so vertex-triangle tests alone would let them interlock
    verts2d = np.array([[-1.0, 0.0], [1.0, 0.0], [0.3, -0.05], [10.0, 10.0], [10.6, 10.0], [10.3, 10.45]])
    model = build_cloth_model(verts2d, np.array([[0, 1, 2], [3, 4, 5]]), resolve_material("cotton-shirting"))
    x0 = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.3, -0.05, 0.0],
                   [0.0, -0.3, 0.05], [0.0, 0.3, 0.05], [0.0, 0.0, 0.5]])
    v = np.zeros_like(x0)
    v[3:, 2] = -6.0
    x1 = x0 + DT * v
    assert count_intersecting_triangle_pairs(x1, model.triangles) == 1  # without a response
    col = SelfCollider(model, thickness=THICK)
    x, out = col.end_step(x0, x1, v, DT)
    assert count_intersecting_triangle_pairs(x, model.triangles) == 0
    assert col.stats["unresolved"] == 0
    # B's bottom edge still passes above A's edge where they cross (x = y = 0)
    assert 0.5 * (x[3, 2] + x[4, 2]) > 0.5 * (x[0, 2] + x[1, 2])
    assert np.allclose((out * model.mass[:, None]).sum(axis=0), (v * model.mass[:, None]).sum(axis=0))


def test_one_broad_phase_serves_the_step_and_gives_what_a_fresh_one_gives():
    model, x, n = two_sheets(gap=0.005)
    rng = np.random.default_rng(5)
    x = x + rng.normal(scale=1e-3, size=x.shape)
    v = rng.normal(scale=0.05, size=x.shape)
    v[n:, 2] -= 0.6  # the upper sheet comes down onto the lower one within the step
    x1 = x + DT * v
    reused = SelfCollider(model, thickness=THICK)
    reused.begin_step(x, v, DT, None)
    small = x + 0.1 * DT * v  # a motion inside the begin-of-step boxes: no new broad phase
    out_small = reused.end_step(x, small, v, DT)
    assert reused.stats["broad_phases"] == 1
    out = reused.end_step(x, x1, v, DT)  # 1 cm of motion: beyond them, a new one
    assert reused.stats["broad_phases"] == 2 and reused.stats["impulses"] > 0
    for motion, got in ((small, out_small), (x1, out)):
        fresh = SelfCollider(model, thickness=THICK)
        want = fresh.end_step(x, motion, v, DT)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
