"""Backward Euler: exact free fall, constraints, stability at large steps, divergence, energy."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import SolverDivergence
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model
from efabric.physics.solvers.implicit import ImplicitEuler, simulate

SHEET = Material(name="sheet", areal_density=0.2, thickness=5e-4, stretch_warp=1000.0,
                 stretch_weft=1000.0, shear=1000.0 / 2.6, poisson_warp_weft=0.3, bending_warp=1e-6,
                 bending_weft=1e-6, bending_bias=1e-6)


def hanging_sheet(n=10, size=1.0):
    verts, tris = rectangle_mesh(size, size, n - 1, n - 1)
    fixed = np.zeros(len(verts), dtype=bool)
    fixed[[0, n - 1]] = True  # the two corners of the x = 0 edge
    model = build_cloth_model(verts, tris, SHEET, fixed=fixed)
    x = np.column_stack([verts, np.ones(len(verts))])
    return model, x


def test_free_fall_matches_the_discrete_backward_euler_solution():
    model, x = hanging_sheet(4)
    model = build_cloth_model(model.uv, model.triangles, SHEET)  # nothing fixed
    solver = ImplicitEuler(model, [Gravity(model)])
    h, steps = 0.05, 8
    state = simulate(solver, model.state(x), h * steps, h)
    # v_k = g k h, x_n = x_0 + h sum_k v_k = x_0 + g h^2 n (n + 1)/2
    assert np.allclose(state.v[:, 2], -9.81 * h * steps)
    assert np.allclose(state.x[:, 2], 1.0 - 9.81 * h * h * steps * (steps + 1) / 2)


def test_prescribed_and_sliding_vertices():
    model, x = hanging_sheet(4)
    model = build_cloth_model(model.uv, model.triangles, SHEET)
    cons = VertexConstraints.free(model.n_vertices)
    cons.fix(np.array([0]), dv=np.array([[0.5, 0.0, 0.0]]))
    cons.slide(np.array([5]), np.array([[0.0, 0.0, 1.0]]))
    solver = ImplicitEuler(model, [Gravity(model), MembraneForce(model)])
    state = solver.step(model.state(x), 0.1, cons)
    assert np.allclose(state.v[0], [0.5, 0.0, 0.0])
    assert abs(state.v[5, 2]) < 1e-12
    assert state.v[9, 2] < -0.5  # a free vertex falls


@pytest.mark.parametrize("dt", [1 / 60, 1 / 30])
def test_hanging_sheet_is_stable_at_large_steps(dt):
    model, x = hanging_sheet(10)
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model)]
    solver = ImplicitEuler(model, forces)
    state = simulate(solver, model.state(x), 1.5, dt)
    assert np.all(np.isfinite(state.x))
    assert np.allclose(state.x[[0, 9]], x[[0, 9]])
    # the sheet hangs below its pins but never further than its diagonal
    dist = np.linalg.norm(state.x - state.x[0], axis=1)
    assert dist.max() < 1.05 * np.sqrt(2.0)
    assert state.x[:, 2].min() < 0.2
    edges = model.edges
    rest = np.linalg.norm(model.uv[edges[:, 0]] - model.uv[edges[:, 1]], axis=1)
    strain = np.linalg.norm(state.x[edges[:, 0]] - state.x[edges[:, 1]], axis=1) / rest - 1
    assert np.abs(strain).mean() < 0.02


class _Poisoned:
    """A force that turns non-finite after t = 0.25 s."""

    def __init__(self, n):
        self.n = n

    def evaluate(self, x, v, t, jacobian=False):
        return ForceResult(np.full((self.n, 3), np.nan if t > 0.25 else 0.0))


def test_non_finite_forces_raise_divergence_naming_the_step():
    model, x = hanging_sheet(4)
    solver = ImplicitEuler(model, [Gravity(model), _Poisoned(model.n_vertices)], max_halvings=2)
    with pytest.raises(SolverDivergence, match=r"step 3 at t = 0.2"):
        simulate(solver, model.state(x), 1.0, 0.1)


def test_velocity_verlet_conserves_energy_with_the_internal_forces():
    """Undamped membrane + bending forces are conservative: explicit symplectic run, tiny drift."""
    verts, tris = rectangle_mesh(0.2, 0.2, 4, 4)
    model = build_cloth_model(verts, tris, SHEET)
    forces = [MembraneForce(model), BendingForce(model)]
    rng = np.random.default_rng(2)
    x = np.column_stack([verts * 1.01, 0.003 * rng.normal(size=len(verts))])
    v = 0.02 * rng.normal(size=x.shape)
    mass = model.mass[:, None]

    def accel_energy(pos):
        r = [f.evaluate(pos, v, 0.0) for f in forces]
        return sum(q.forces for q in r) / mass, sum(q.energy for q in r)

    def total(pos, vel, pot):
        return 0.5 * float(np.sum(mass * vel * vel)) + pot

    a, pot = accel_energy(x)
    e0 = total(x, v, pot)
    dt = 5e-6
    energies = []
    for _ in range(3000):
        v = v + 0.5 * dt * a
        x = x + dt * v
        a, pot = accel_energy(x)
        v = v + 0.5 * dt * a
        energies.append(total(x, v, pot))
    assert pot > 1e-6 * e0  # the mesh really deforms
    assert abs(energies[-1] - e0) / e0 < 1e-4
    assert max(abs(e - e0) for e in energies) / e0 < 1e-3


def test_lagged_terms_reach_the_same_backward_euler_step():
    model, x = hanging_sheet(6)
    membrane, bending, gravity = MembraneForce(model), BendingForce(model), Gravity(model)
    rng = np.random.default_rng(5)
    state = model.state(x + 0.01 * rng.normal(size=x.shape))
    full = ImplicitEuler(model, [membrane, bending, gravity], newton_tol=1e-9, max_newton=30)
    lagged = ImplicitEuler(model, [membrane, gravity], lagged=[bending], newton_tol=1e-9, max_newton=30)
    a, b = full.step(state, 0.01), lagged.step(state, 0.01)
    assert np.abs(a.v - b.v).max() < 1e-6
    assert b.info["newton"] >= a.info["newton"]


def test_cg_and_direct_solvers_agree():
    model, x = hanging_sheet(6)
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model)]
    state = model.state(x)
    direct = ImplicitEuler(model, forces, newton_tol=1e-8, max_newton=40).step(state, 1 / 60)
    cg = ImplicitEuler(model, forces, newton_tol=1e-8, max_newton=40, linear_solver="cg",
                       cg_tol=1e-10).step(state, 1 / 60)
    assert np.abs(direct.v - cg.v).max() < 1e-5
