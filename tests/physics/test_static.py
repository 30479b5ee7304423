"""Static equilibrium: analytic uniaxial tension, load continuation, flat-sheet sag, divergence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from efabric.errors import SolverDivergence
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.loads import Gravity, PointLoads
from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model
from efabric.physics.solvers.static import solve_static

E1 = 600.0


def _strip(nu=0.0, length=0.2, width=0.05, nx=6, ny=3):
    mat = Material(name="t", areal_density=0.2, thickness=5e-4, stretch_warp=E1, stretch_weft=300.0,
                   shear=30.0, poisson_warp_weft=nu, bending_warp=1e-6, bending_weft=1e-6,
                   bending_bias=1e-6)
    verts, tris = rectangle_mesh(length, width, nx, ny)
    model = build_cloth_model(verts, tris, mat)
    return model, np.column_stack([verts, np.zeros(len(verts))])


def _uniaxial_constraints(model, x):
    """Plane problem (z held); left end slides along y only; one left vertex fully held."""
    c = VertexConstraints.free(model.n_vertices)
    c.slide(np.arange(model.n_vertices), np.tile([0.0, 0.0, 1.0], (model.n_vertices, 1)))
    left = np.flatnonzero(np.isclose(x[:, 0], 0.0))
    c.slide(left, np.tile([1.0, 0.0, 0.0], (len(left), 1)))
    c.fix(left[:1])
    return c


def _end_loads(x, total):
    """Consistent nodal loads of a uniform traction on the right end (half weight at the corners)."""
    right = np.flatnonzero(np.isclose(x[:, 0], x[:, 0].max()))
    right = right[np.argsort(x[right, 1])]
    share = np.full(len(right), 1.0)
    share[[0, -1]] = 0.5
    share /= share.sum()
    return PointLoads(right, np.outer(share * total, [1.0, 0.0, 0.0]))


@pytest.mark.parametrize("steps", [1, 4])
def test_uniaxial_tension_matches_st_venant_kirchhoff_closed_form(steps):
    model, x0 = _strip()
    force = 8.0  # N on a 5 cm strip: 160 N/m, a 25 % stretch
    res = solve_static(model, [MembraneForce(model)], x0, loads=[_end_loads(x0, force)],
                       constraints=_uniaxial_constraints(model, x0), load_steps=steps)
    assert res.converged
    assert {h[0] for h in res.history} == set(range(1, steps + 1))
    # nu = 0: N = E1 * lam * (lam^2 - 1) / 2 per unit rest width, homogeneous in the strip.
    lam = brentq(lambda s: E1 * s * (s * s - 1) / 2 - force / 0.05, 1.0, 2.0, xtol=1e-15)
    stretch = (res.x[:, 0] / np.where(x0[:, 0] > 0, x0[:, 0], np.nan))
    assert np.nanmax(np.abs(stretch - lam)) <= 1e-9
    assert np.abs(res.x[:, 1] - x0[:, 1]).max() <= 1e-9  # no lateral contraction for nu = 0
    assert res.residual <= 1e-9 * force


def test_poisson_contraction_of_a_free_strip():
    model, x0 = _strip(nu=0.3)
    force = 0.03  # small strain: linear theory eps_2 = -nu12 eps_1
    res = solve_static(model, [MembraneForce(model)], x0, loads=[_end_loads(x0, force)],
                       constraints=_uniaxial_constraints(model, x0))
    eps1 = res.x[:, 0].max() / 0.2 - 1
    eps2 = np.ptp(res.x[:, 1]) / 0.05 - 1
    assert eps1 == pytest.approx(force / 0.05 / E1, rel=2e-3)
    assert eps2 == pytest.approx(-0.3 * eps1, rel=2e-3)


def test_flat_sheet_sags_under_gravity_with_singular_initial_tangent():
    model, x0 = _strip(length=0.3, width=0.3, nx=6, ny=6)
    edge = np.zeros(model.n_vertices, dtype=bool)
    edge[model.edges[model.edge_triangles[:, 1] < 0].ravel()] = True
    res = solve_static(model, [MembraneForce(model)], x0, loads=[Gravity(model)], constraints=edge,
                       load_steps=2, max_iter=100)
    assert res.converged
    assert res.x[:, 2].min() < -1e-3
    # The membrane carries the weight of every free vertex into the clamped border.
    internal = MembraneForce(model).evaluate(res.x, 0 * x0, 0.0).forces
    assert -internal[edge].sum(axis=0)[2] == pytest.approx(model.mass[~edge].sum() * 9.81, rel=1e-6)
    centre = np.argmin(np.linalg.norm(x0[:, :2] - 0.15, axis=1))
    assert res.x[centre, 2] == pytest.approx(res.x[:, 2].min())


class _Poison:
    def evaluate(self, x, v, t, jacobian=False):
        return ForceResult(np.full_like(x, np.nan))


def test_non_finite_forces_raise_divergence_naming_the_step():
    model, x0 = _strip()
    with pytest.raises(SolverDivergence, match="load step 1, iteration 0"):
        solve_static(model, [MembraneForce(model), _Poison()], x0)


def test_tip_loaded_cantilever_converges_in_few_newton_steps_per_load_step():
    """Stiff membrane plus soft bending, large rotation: the non-monotone Newton must cope."""
    from efabric.physics.forces.bending import BendingForce, mirror_points

    ea, ei, width = 2 * np.sqrt(3) * 1e-3, 2 * np.sqrt(3) * 1e-9, 0.05
    mat = Material(name="e", areal_density=0.1, thickness=1e-3, stretch_warp=ea, stretch_weft=ea,
                   shear=ea / 2.6, poisson_warp_weft=0.0, bending_warp=ei, bending_weft=ei, bending_bias=ei)
    verts, tris = rectangle_mesh(1.0, width, 16, 1)
    model = build_cloth_model(verts, tris, mat)
    x0 = np.column_stack([verts, np.zeros(len(verts))])
    left = np.flatnonzero(verts[:, 0] == 0)
    right = np.flatnonzero(np.isclose(verts[:, 0], 1.0))
    clamp = model.edges[np.all(np.isin(model.edges, left), axis=1)]
    bending = BendingForce(model, clamped_edges=clamp, clamp_points=mirror_points(model, clamp, x0))
    tip = 5 * ei * width  # lambda = P L^2 / EI = 5
    loads = PointLoads(right, np.tile([0.0, 0.0, -tip / 2], (2, 1)))
    res = solve_static(model, [MembraneForce(model), bending], x0, loads=[loads], constraints=np.isin(
        np.arange(model.n_vertices), left), load_steps=5, max_iter=40)
    assert res.converged
    assert res.iterations <= 5 * 25
    assert -res.x[right, 2].mean() > 0.5  # a large deflection (elastica: v/L = 0.71), not the flat start
    assert res.residual <= 1e-8 * tip


def test_wind_equilibrium_with_the_residual_merit():
    from efabric.physics.forces.loads import Wind

    model, x0 = _strip(length=0.2, width=0.2, nx=4, ny=4)
    edge = np.zeros(model.n_vertices, dtype=bool)
    edge[model.edges[model.edge_triangles[:, 1] < 0].ravel()] = True
    wind = Wind(model, [0.0, 0.0, 5.0], drag_coefficient=1.0)
    x0 = x0 + [0.0, 0.0, 0.0]
    x0[~edge, 2] = 1e-3  # off the flat state, where drag and membrane are both smooth
    res = solve_static(model, [MembraneForce(model)], x0, loads=[wind], constraints=edge, load_steps=2,
                       merit="residual", max_iter=60)
    assert res.converged and res.x[:, 2].max() > 1e-3
    total_wind = wind.evaluate(res.x, 0 * x0, 0.0).forces
    internal = MembraneForce(model).evaluate(res.x, 0 * x0, 0.0).forces
    assert internal[edge].sum(axis=0)[2] == pytest.approx(total_wind[~edge].sum(axis=0)[2], rel=1e-6)
