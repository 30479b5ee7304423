"""Adaptive ODE integration: analytic free fall, fixed vertices, energy, agreement with implicit Euler."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import SolverDivergence
from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.bending import BendingForce
from efabric.physics.forces.loads import Gravity
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model
from efabric.physics.simulation import Simulation, simulate
from efabric.physics.solvers import BackwardEuler
from efabric.physics.solvers.ode import integrate_ode

SHEET = Material(name="sheet", areal_density=0.2, thickness=5e-4, stretch_warp=100.0,
                 stretch_weft=100.0, shear=40.0, poisson_warp_weft=0.3, bending_warp=1e-6,
                 bending_weft=1e-6, bending_bias=1e-6)


def sheet(n=4, pinned=True):
    verts, tris = rectangle_mesh(0.3, 0.3, n - 1, n - 1)
    fixed = np.zeros(len(verts), dtype=bool)
    if pinned:
        fixed[[0, n - 1]] = True
    model = build_cloth_model(verts, tris, SHEET, fixed=fixed)
    return model, np.column_stack([verts, np.ones(len(verts))])


@pytest.mark.parametrize("method", ["BDF", "LSODA"])
def test_free_fall_is_exact(method):
    model, x = sheet(pinned=False)
    frames = []
    end = integrate_ode(model, [Gravity(model)], model.state(x), 0.4, method=method, precision=1e-8,
                        frame_dt=0.1, on_frame=frames.append)
    assert [round(f.t, 12) for f in frames] == [0.0, 0.1, 0.2, 0.3, 0.4]
    assert np.allclose(end.x[:, 2], 1.0 - 0.5 * 9.81 * 0.4**2, atol=1e-6)
    assert np.allclose(end.v[:, 2], -9.81 * 0.4, atol=1e-6)


def test_pinned_sheet_keeps_pins_and_implicit_euler_converges_to_it():
    model, x = sheet(5)
    forces = [MembraneForce(model), BendingForce(model), Gravity(model)]
    bdf = integrate_ode(model, forces, model.state(x), 0.2, precision=1e-8)
    lsoda = integrate_ode(model, forces, model.state(x), 0.2, method="LSODA", precision=1e-8)
    assert np.array_equal(bdf.x[model.fixed], x[model.fixed])
    assert bdf.info["njev"] >= 1
    assert bdf.x[-1, 2] < 0.95  # the free corner really swings down
    assert np.abs(bdf.x - lsoda.x).max() < 1e-5
    # backward Euler is first order: halving dt halves its distance to the ODE solution
    errs = []
    for dt in (1e-3, 5e-4):
        be = simulate(Simulation(BackwardEuler(model, forces, newton_tol=1e-8), model.state(x)), 0.2, dt)
        errs.append(np.abs(be.x - bdf.x).max())
    assert 1.7 < errs[0] / errs[1] < 2.3


def test_energy_is_conserved_without_damping():
    model, x = sheet(4, pinned=False)
    forces = [MembraneForce(model), BendingForce(model)]
    rng = np.random.default_rng(0)
    x = x + 0.003 * rng.normal(size=x.shape)
    state = model.state(x)

    def energy(s):
        pot = sum(f.evaluate(s.x, s.v, 0.0).energy for f in forces)
        return pot + 0.5 * float(np.sum(model.mass[:, None] * s.v**2))

    end = integrate_ode(model, forces, state, 0.05, method="LSODA", precision=1e-10)
    assert abs(energy(end) - energy(state)) < 1e-4 * energy(state)


def test_non_finite_forces_raise_divergence_with_the_time():
    model, x = sheet(3)

    class Poisoned:
        def evaluate(self, x, v, t, jacobian=False):
            return ForceResult(np.full((model.n_vertices, 3), np.nan if t > 0.1 else 0.0))

    with pytest.raises(SolverDivergence, match="LSODA.*non-finite forces at t = ") as err:
        integrate_ode(model, [Gravity(model), Poisoned()], model.state(x), 1.0, method="LSODA")
    assert float(err.value.problem.split("t = ")[1].split()[0]) > 0.1
