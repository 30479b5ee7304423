"""Gravity, mass damping, wind drag, point loads and the load scaling used by continuation."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.physics.forces.loads import Gravity, MassDamping, PointLoads, ScaledForce, Wind
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material
from efabric.physics.model import build_cloth_model


def _model(damping_mass=0.0):
    mat = Material(name="t", areal_density=0.25, thickness=5e-4, stretch_warp=500.0, stretch_weft=500.0,
                   shear=50.0, poisson_warp_weft=0.2, bending_warp=1e-6, bending_weft=1e-6,
                   bending_bias=1e-6, damping_mass=damping_mass)
    verts, tris = rectangle_mesh(0.4, 0.3, 4, 3)
    model = build_cloth_model(verts, tris, mat)
    return model, np.column_stack([verts, np.zeros(len(verts))])


def _fd_dfdv(term, x, v, h=1e-6):
    cols = []
    for i in range(v.size):
        dv = np.zeros(v.size)
        dv[i] = h
        fp = term.evaluate(x, v + dv.reshape(v.shape), 0.0).forces.ravel()
        fm = term.evaluate(x, v - dv.reshape(v.shape), 0.0).forces.ravel()
        cols.append((fp - fm) / (2 * h))
    return np.column_stack(cols)


def test_gravity_totals_the_weight_and_is_an_energy_gradient():
    model, x = _model()
    r = Gravity(model).evaluate(x, 0 * x, 0.0)
    assert r.forces.sum(axis=0) == pytest.approx([0, 0, -9.81 * 0.25 * 0.4 * 0.3])
    lifted = Gravity(model).evaluate(x + [0, 0, 0.1], 0 * x, 0.0).energy
    assert lifted - r.energy == pytest.approx(9.81 * 0.25 * 0.4 * 0.3 * 0.1)


def test_mass_damping_from_material_equals_rate_times_mass():
    model, x = _model(damping_mass=0.7)
    v = np.random.default_rng(0).normal(size=x.shape)
    r = MassDamping(model).evaluate(x, v, 0.0, jacobian=True)
    assert np.allclose(r.forces, -0.7 * model.mass[:, None] * v)
    assert np.allclose(r.dfdv.toarray(), _fd_dfdv(MassDamping(model), x, v))
    assert np.allclose(MassDamping(model, rate=0.7).evaluate(x, v, 0.0).forces, r.forces)


def test_wind_drag_on_a_flat_sheet():
    model, x = _model()
    w = np.array([0.0, 0.0, 3.0])
    f = Wind(model, w, drag_coefficient=1.2).evaluate(x, 0 * x, 0.0).forces
    assert f.sum(axis=0) == pytest.approx([0, 0, 0.5 * 1.2 * 1.2 * 0.4 * 0.3 * 9.0])
    # Wind along the plane and a sheet moving with the wind feel no drag.
    assert np.abs(Wind(model, [2.0, 1.0, 0.0]).evaluate(x, 0 * x, 0.0).forces).max() == 0.0
    assert np.abs(Wind(model, w).evaluate(x, np.tile(w, (len(x), 1)), 0.0).forces).max() <= 1e-15


def test_wind_velocity_jacobian_matches_central_differences():
    model, x = _model()
    rng = np.random.default_rng(1)
    x = x + rng.normal(scale=0.02, size=x.shape)
    v = rng.normal(scale=0.5, size=x.shape)
    term = Wind(model, lambda t: np.array([1.0, 0.5, 4.0]), drag_coefficient=0.9)
    jac = term.evaluate(x, v, 0.0, jacobian=True).dfdv.toarray()
    assert np.abs(jac - _fd_dfdv(term, x, v)).max() <= 1e-7 * np.abs(jac).max()


def test_point_loads_add_up_and_scale():
    model, x = _model()
    loads = PointLoads([0, 3, 3], np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, -1.0]]))
    f = loads.evaluate(x, 0 * x, 0.0).forces
    assert f[0].tolist() == [1, 0, 0] and f[3].tolist() == [0, 2, -1]
    assert np.count_nonzero(f) == 3
    shifted = loads.evaluate(x + [0.1, 0.2, 0.3], 0 * x, 0.0).energy - loads.evaluate(x, 0 * x, 0.0).energy
    assert shifted == pytest.approx(-(1 * 0.1 + 2 * 0.2 - 1 * 0.3))
    half = ScaledForce(MassDamping(model, rate=1.0), 0.5).evaluate(x, np.ones_like(x), 0.0, jacobian=True)
    assert np.allclose(half.forces, -0.5 * model.mass[:, None])
    assert np.allclose(half.dfdv.diagonal(), -0.5 * np.repeat(model.mass, 3))


def test_wind_position_jacobian_matches_central_differences():
    model, x = _model()
    rng = np.random.default_rng(2)
    x = x + rng.normal(scale=0.02, size=x.shape)
    v = rng.normal(scale=0.5, size=x.shape)
    term = Wind(model, [1.0, -0.5, 4.0], drag_coefficient=1.1)
    jac = term.evaluate(x, v, 0.0, jacobian=True).dfdx.toarray()
    h = 1e-7
    fd = np.column_stack([
        (term.evaluate(x + h * d.reshape(x.shape), v, 0.0).forces
         - term.evaluate(x - h * d.reshape(x.shape), v, 0.0).forces).ravel() / (2 * h)
        for d in np.eye(x.size)])
    assert np.abs(jac - fd).max() <= 1e-6 * np.abs(jac).max()
