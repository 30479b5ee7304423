"""Backward Euler and BDF2: exact free fall, constraints, convergence order, stability at large
steps, divergence, energy, merits, collisions."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from efabric.errors import SolverDivergence
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import State, build_cloth_model
from efabric.physics.simulation import Simulation, simulate
from efabric.physics.solvers import BDF2, SCHEMES, BackwardEuler, Control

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
    solver = BackwardEuler(model, [Gravity(model)])
    h, steps = 0.05, 8
    state = simulate(Simulation(solver, model.state(x)), h * steps, h)
    # v_k = g k h, x_n = x_0 + h sum_k v_k = x_0 + g h^2 n (n + 1)/2
    assert np.allclose(state.v[:, 2], -9.81 * h * steps)
    assert np.allclose(state.x[:, 2], 1.0 - 9.81 * h * h * steps * (steps + 1) / 2)


def test_prescribed_and_sliding_vertices():
    model, x = hanging_sheet(4)
    model = build_cloth_model(model.uv, model.triangles, SHEET)
    cons = VertexConstraints.free(model.n_vertices)
    cons.fix(np.array([0]), dv=np.array([[0.5, 0.0, 0.0]]))
    cons.slide(np.array([5]), np.array([[0.0, 0.0, 1.0]]))
    solver = BackwardEuler(model, [Gravity(model), MembraneForce(model)])
    state = solver.advance(model.state(x), 0.1, Control(cons))
    assert np.allclose(state.v[0], [0.5, 0.0, 0.0])
    assert abs(state.v[5, 2]) < 1e-12
    assert state.v[9, 2] < -0.5  # a free vertex falls


@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
@pytest.mark.parametrize("dt", [1 / 60, 1 / 30])
def test_hanging_sheet_is_stable_at_large_steps(dt, scheme):
    model, x = hanging_sheet(10)
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model)]
    solver = SCHEMES[scheme](model, forces)
    state = simulate(Simulation(solver, model.state(x)), 1.5, dt)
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
    solver = BackwardEuler(model, [Gravity(model), _Poisoned(model.n_vertices)], max_halvings=2)
    with pytest.raises(SolverDivergence, match=r"step 3 at t = 0.2"):
        simulate(Simulation(solver, model.state(x)), 1.0, 0.1)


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
    full = BackwardEuler(model, [membrane, bending, gravity], newton_tol=1e-9, max_newton=30)
    lagged = BackwardEuler(model, [membrane, gravity], lagged=[bending], newton_tol=1e-9, max_newton=30)
    a, b = full.advance(state, 0.01), lagged.advance(state, 0.01)
    assert np.abs(a.v - b.v).max() < 1e-6
    assert b.info["newton"] >= a.info["newton"]


def test_cg_and_direct_solvers_agree():
    model, x = hanging_sheet(6)
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model)]
    state = model.state(x)
    direct = BackwardEuler(model, forces, newton_tol=1e-8, max_newton=40).advance(state, 1 / 60)
    cg = BackwardEuler(model, forces, newton_tol=1e-8, max_newton=40, linear_solver="cg",
                       cg_tol=1e-10).advance(state, 1 / 60)
    assert np.abs(direct.v - cg.v).max() < 1e-5


class _Harmonic:
    """f = -m omega^2 (x - x_rest) on every vertex: x(t) = x_rest + a cos(omega t) from rest."""

    def __init__(self, model, rest, omega):
        self.k = np.repeat(model.mass * omega * omega, 3)
        self.rest = rest

    def evaluate(self, x, v, t, jacobian=False):
        d = x - self.rest
        k = self.k.reshape(-1, 3)
        return ForceResult(-k * d, sp.diags(-self.k) if jacobian else None, None,
                           0.5 * float(np.sum(k * d * d)))


def _oscillator_error(scheme, h, omega=2 * np.pi, t_end=1.0):
    model, x = hanging_sheet(3)
    model = build_cloth_model(model.uv, model.triangles, SHEET)  # nothing fixed
    rest = x.copy()
    start = rest + [0.0, 0.0, 0.01]
    solver = SCHEMES[scheme](model, [_Harmonic(model, rest, omega)], newton_tol=1e-12)
    state = simulate(Simulation(solver, model.state(start)), t_end, h)
    exact = 0.01 * np.cos(omega * t_end)
    return abs(state.x[0, 2] - rest[0, 2] - exact)


@pytest.mark.parametrize(("scheme", "order"), [("euler", 1), ("bdf2", 2)])
def test_convergence_order_on_a_harmonic_oscillator(scheme, order):
    errors = [_oscillator_error(scheme, h) for h in (1 / 100, 1 / 200, 1 / 400)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - order) < 0.1), rates


def test_bdf2_is_far_less_dissipative_than_backward_euler():
    # one period of a 1 Hz oscillator at 20 steps per period
    euler, bdf2 = _oscillator_error("euler", 1 / 20), _oscillator_error("bdf2", 1 / 20)
    assert bdf2 < 0.25 * euler


def test_bdf2_starts_with_a_backward_euler_step_and_restarts_on_a_foreign_state():
    model, x = hanging_sheet(5)
    forces = [MembraneForce(model, projected=True), Gravity(model)]
    kw = {"newton_tol": 1e-10, "max_newton": 40}
    euler, bdf2 = BackwardEuler(model, forces, **kw), BDF2(model, forces, **kw)
    state = model.state(x)
    a, b = euler.advance(state, 0.02), bdf2.advance(state, 0.02)
    assert np.abs(a.x - b.x).max() < 1e-9
    # continuing its own state: a BDF2 step (differs); from another state: backward Euler again
    assert np.abs(euler.advance(a, 0.02).x - bdf2.advance(b, 0.02).x).max() > 1e-6
    again = model.state(a.x + 1e-3)
    assert np.abs(euler.advance(again, 0.02).x - bdf2.advance(again, 0.02).x).max() < 1e-9


@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
def test_energy_and_residual_merits_reach_the_same_step(scheme):
    model, x = hanging_sheet(6)
    forces = [MembraneForce(model, projected=True), Gravity(model)]
    rng = np.random.default_rng(3)
    state = model.state(x + 0.01 * rng.normal(size=x.shape))
    steps = {}
    for merit in ("energy", "residual"):
        solver = SCHEMES[scheme](model, forces, lagged=[BendingForce(model)], merit=merit,
                               newton_tol=1e-9, max_newton=60)
        steps[merit] = solver.advance(solver.advance(state, 0.01), 0.01)
    assert np.abs(steps["energy"].v - steps["residual"].v).max() < 1e-6


def test_bdf2_history_lives_in_the_state():
    model, x = hanging_sheet(5)
    forces = [MembraneForce(model, projected=True), Gravity(model)]
    kw = {"newton_tol": 1e-10, "max_newton": 40}
    first = BDF2(model, forces, **kw).advance(model.state(x), 0.02)
    assert first.previous is not None and np.array_equal(first.previous[0], x)
    # a fresh solver continues a state exactly as the one that made it; without history it restarts
    a = BDF2(model, forces, **kw).advance(first, 0.02)
    b = BDF2(model, forces, **kw).advance(first.copy(), 0.02)
    euler = BackwardEuler(model, forces, **kw).advance(first, 0.02)
    assert np.array_equal(a.x, b.x) and np.abs(a.x - euler.x).max() > 1e-6
    fresh = BDF2(model, forces, **kw).advance(State(first.x, first.v, first.t), 0.02)
    assert np.abs(fresh.x - euler.x).max() < 1e-9


def test_unknown_merit_is_refused():
    model, _ = hanging_sheet(3)
    with pytest.raises(ValueError, match="merit"):
        BackwardEuler(model, [Gravity(model)], merit="work")


def test_bdf2_non_finite_forces_raise_divergence_naming_the_step():
    model, x = hanging_sheet(4)
    solver = BDF2(model, [Gravity(model), _Poisoned(model.n_vertices)], max_halvings=2)
    with pytest.raises(SolverDivergence, match=r"step 3 at t = 0.2"):
        simulate(Simulation(solver, model.state(x)), 1.0, 0.1)


def test_bdf2_sheet_rests_on_a_box_without_penetration():
    import trimesh

    from efabric.lab.library import resolve_material
    from efabric.physics.collision.body import BodyCollider
    from efabric.physics.collision.checks import count_inside
    from efabric.physics.forces.loads import MassDamping

    box = trimesh.creation.box(extents=(0.3, 0.3, 0.2))
    body = (np.array(box.vertices), np.array(box.faces))
    col = BodyCollider(*body, thickness=4e-3, friction=0.5)
    p2, tris = rectangle_mesh(0.4, 0.4, 8, 8)
    p2 = p2 - 0.2
    model = build_cloth_model(p2, tris, resolve_material("cotton-shirting"))
    forces = [MembraneForce(model, projected=True), BendingForce(model, psd=True), Gravity(model),
              MassDamping(model, 1.0)]
    solver = BDF2(model, forces, max_newton=30)
    state = model.state(np.column_stack([p2, np.full(len(p2), 0.13)]))
    for _ in range(60):
        state = solver.advance(state, 1 / 60, None, col)
        assert count_inside(state.x, *body) == 0
    assert col.signed_distance(state.x)[0].min() > 0.99 * 4e-3
    top = np.abs(state.x[:, :2]).max(axis=1) < 0.14
    assert np.linalg.norm(state.v, axis=1)[top].max() < 1e-3
    assert np.allclose(state.x[top, 2], 0.1 + 4e-3, atol=2e-4)
