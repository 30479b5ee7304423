"""Strain-rosette membrane: CST/St. Venant-Kirchhoff equivalence, Jacobians, invariants, curves."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.physics.forces.membrane import MembraneForce
from efabric.physics.grid import rectangle_mesh
from efabric.physics.material import Material, PiecewiseLinearCurve
from efabric.physics.model import build_cloth_model


def _material(**kw) -> Material:
    base = dict(name="t", areal_density=0.2, thickness=5e-4, stretch_warp=800.0, stretch_weft=300.0,
                shear=40.0, poisson_warp_weft=0.3, bending_warp=1e-6, bending_weft=1e-6,
                bending_bias=1e-6)
    base.update(kw)
    return Material(**base)


def _sheet(material, warp_angle=0.3, nx=4, ny=3, seed=0):
    rng = np.random.default_rng(seed)
    verts, tris = rectangle_mesh(0.3, 0.2, nx, ny)
    verts = verts + rng.normal(scale=0.01, size=verts.shape)  # irregular triangles
    model = build_cloth_model(verts, tris, material, warp=(np.cos(warp_angle), np.sin(warp_angle)))
    return model, np.column_stack([verts, np.zeros(len(verts))])


def _cst_stvk(model, x, q_per_triangle):
    """Independent CST: F = Ds Dm^-1 in each triangle's material frame, S = Q E, f = -A P Dm^-T."""
    forces = np.zeros_like(x)
    energy = 0.0
    q_all = np.broadcast_to(q_per_triangle, (model.n_triangles, 3, 3))
    for tri, rest, q in zip(model.triangles, model.rest_tri_uv, q_all, strict=True):
        dm = np.column_stack([rest[1] - rest[0], rest[2] - rest[0]])
        ds = np.column_stack([x[tri[1]] - x[tri[0]], x[tri[2]] - x[tri[0]]])
        f = ds @ np.linalg.inv(dm)
        e = 0.5 * (f.T @ f - np.eye(2))
        voigt = np.array([e[0, 0], e[1, 1], 2 * e[0, 1]])
        sv = q @ voigt
        s = np.array([[sv[0], sv[2]], [sv[2], sv[1]]])
        area = 0.5 * abs(np.linalg.det(dm))
        energy += area * 0.5 * voigt @ sv
        h = -area * (f @ s) @ np.linalg.inv(dm).T
        forces[tri[1]] += h[:, 0]
        forces[tri[2]] += h[:, 1]
        forces[tri[0]] -= h[:, 0] + h[:, 1]
    return forces, energy


@pytest.mark.parametrize("seed", range(4))
def test_linear_membrane_equals_cst_stvk_to_round_off(seed):
    rng = np.random.default_rng(seed)
    mat = _material(stretch_warp=rng.uniform(100, 2000), stretch_weft=rng.uniform(100, 2000),
                    shear=rng.uniform(10, 100), poisson_warp_weft=rng.uniform(0, 0.4))
    model, x0 = _sheet(mat, warp_angle=rng.uniform(0, np.pi), seed=seed)
    x = x0 + rng.normal(scale=0.02, size=x0.shape)  # large, random 3D deformation
    r = MembraneForce(model).evaluate(x, np.zeros_like(x), 0.0)
    ref_f, ref_e = _cst_stvk(model, x, mat.plane_stress_matrix())
    scale = np.abs(ref_f).max()
    assert np.abs(r.forces - ref_f).max() <= 1e-12 * scale
    assert r.energy == pytest.approx(ref_e, rel=1e-12)


def test_each_triangle_uses_its_own_material():
    soft, stiff = _material(name="soft"), _material(name="stiff", stretch_warp=3000.0, shear=90.0)
    verts, tris = rectangle_mesh(0.3, 0.2, 4, 3)
    which = (np.arange(len(tris)) % 3 == 0).astype(np.int64)
    model = build_cloth_model(verts, tris, [soft, stiff], tri_material=which, warp=(0.6, 0.8))
    rng = np.random.default_rng(7)
    x = np.column_stack([verts, np.zeros(len(verts))]) + rng.normal(scale=0.01, size=(len(verts), 3))
    q = np.array([soft.plane_stress_matrix(), stiff.plane_stress_matrix()])[which]
    ref, _ = _cst_stvk(model, x, q)
    forces = MembraneForce(model).evaluate(x, 0 * x, 0.0).forces
    assert np.abs(forces - ref).max() <= 1e-12 * np.abs(ref).max()


def _curve_material():
    warp = PiecewiseLinearCurve((-0.05, 0.0, 0.02, 0.06), (-2.0, 0.0, 8.0, 60.0))
    weft = PiecewiseLinearCurve((-0.1, 0.0, 0.1), (-5.0, 0.0, 40.0))
    shear = PiecewiseLinearCurve((-0.5, 0.0, 0.5), (-30.0, 0.0, 30.0))
    return _material(curve_warp=warp, curve_weft=weft, curve_shear=shear, stretch_warp=400.0,
                     stretch_weft=400.0, shear=60.0, poisson_warp_weft=0.2)


def _deformed(curved, seed, nx=2, ny=2, scale=0.005):
    model, x0 = _sheet(_curve_material() if curved else _material(), nx=nx, ny=ny)
    return model, x0 + np.random.default_rng(seed).normal(scale=scale, size=x0.shape)


def _finite_difference_check(model, x, projected=False, h=1e-7):
    term = MembraneForce(model, projected=projected)
    v = np.zeros_like(x)
    jac = term.evaluate(x, v, 0.0, jacobian=True).dfdx.toarray()
    flat = x.ravel()
    fd = np.zeros_like(jac)
    for i in range(flat.size):
        xp, xm = flat.copy(), flat.copy()
        xp[i] += h
        xm[i] -= h
        fp = term.evaluate(xp.reshape(x.shape), v, 0.0).forces.ravel()
        fm = term.evaluate(xm.reshape(x.shape), v, 0.0).forces.ravel()
        fd[:, i] = (fp - fm) / (2 * h)
    return jac, fd


@pytest.mark.parametrize("curved", [False, True])
def test_jacobian_matches_central_differences(curved):
    model, x = _deformed(curved, 5)
    jac, fd = _finite_difference_check(model, x)
    assert np.abs(jac - fd).max() <= 1e-6 * np.abs(jac).max()
    assert np.allclose(jac, jac.T, atol=1e-9 * np.abs(jac).max())


@pytest.mark.parametrize("curved", [False, True])
def test_forces_are_energy_gradients(curved):
    model, x = _deformed(curved, 9)
    rng = np.random.default_rng(1)
    term = MembraneForce(model)
    f = term.evaluate(x, 0 * x, 0.0).forces
    direction = rng.normal(size=x.shape)
    h = 1e-6
    ep = term.evaluate(x + h * direction, 0 * x, 0.0).energy
    em = term.evaluate(x - h * direction, 0 * x, 0.0).energy
    assert (ep - em) / (2 * h) == pytest.approx(-np.sum(f * direction), rel=1e-6)


def test_projected_jacobian_is_positive_semidefinite_under_compression():
    model, x0 = _sheet(_material(), nx=2, ny=2)
    x = x0 * np.array([0.8, 0.9, 1.0])  # compressed: exact tangent is indefinite
    exact = -MembraneForce(model).evaluate(x, 0 * x, 0.0, jacobian=True).dfdx.toarray()
    proj = -MembraneForce(model, projected=True).evaluate(x, 0 * x, 0.0, jacobian=True).dfdx.toarray()
    assert np.linalg.eigvalsh(exact).min() < -1e-3 * np.abs(exact).max()
    assert np.linalg.eigvalsh(proj).min() >= -1e-10 * np.abs(proj).max()


def test_closed_form_psd_projection_equals_eigenvalue_clamping():
    from efabric.physics.forces.membrane import _clamp_psd

    rng = np.random.default_rng(11)
    for _ in range(200):
        h = np.zeros((3, 3))
        h[:2, :2] = rng.normal(size=(2, 2))
        h[:2, :2] += h[:2, :2].T
        h[2, 2] = rng.normal()
        w, v = np.linalg.eigh(h)
        expected = (v * np.maximum(w, 0.0)) @ v.T
        _clamp_psd(h)
        assert np.allclose(h, expected, atol=1e-12)


def test_projected_jacobian_of_a_curve_law_is_positive_semidefinite():
    soft = PiecewiseLinearCurve((-0.1, 0.0, 0.1), (-1.0, 0.0, 100.0))  # fabric: soft in compression
    mat = _material(curve_warp=soft, curve_weft=soft, stretch_warp=1000.0, stretch_weft=1000.0,
                    poisson_warp_weft=0.45)
    model, x0 = _sheet(mat, nx=2, ny=2)
    x = x0 * np.array([0.95, 0.97, 1.0])
    exact = -MembraneForce(model).evaluate(x, 0 * x, 0.0, jacobian=True).dfdx.toarray()
    proj = -MembraneForce(model, projected=True).evaluate(x, 0 * x, 0.0, jacobian=True).dfdx.toarray()
    assert np.linalg.eigvalsh(exact).min() < -1e-3 * np.abs(exact).max()
    assert np.linalg.eigvalsh(proj).min() >= -1e-10 * np.abs(proj).max()


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_patch_test_uniform_strain_gives_zero_interior_forces():
    model, x0 = _sheet(_material(), nx=5, ny=4)
    grad = np.array([[1.03, 0.02, 0.0], [-0.01, 0.97, 0.0], [0.05, 0.04, 1.0]])
    x = x0 @ grad.T  # homogeneous deformation of the plane z = 0 (stretch, shear and tilt)
    f = MembraneForce(model).evaluate(x, 0 * x, 0.0).forces
    interior = np.ones(model.n_vertices, dtype=bool)
    interior[model.edges[model.edge_triangles[:, 1] < 0].ravel()] = False
    assert interior.sum() >= 4
    assert np.abs(f[interior]).max() <= 1e-12 * np.abs(f).max()
    assert np.abs(f).max() > 1e-3


@pytest.mark.parametrize("curved", [False, True])
def test_rigid_motion_gives_zero_force(curved):
    model, x0 = _sheet(_curve_material() if curved else _material())
    rng = np.random.default_rng(2)
    x = x0 @ _rotation(rng).T + rng.normal(size=3)
    r = MembraneForce(model).evaluate(x, 0 * x, 0.0)
    assert np.abs(r.forces).max() <= 1e-10
    assert abs(r.energy) <= 1e-14


@pytest.mark.parametrize("curved", [False, True])
def test_internal_forces_have_zero_total_force_and_torque(curved):
    model, x = _deformed(curved, 3, nx=4, ny=3, scale=0.01)
    f = MembraneForce(model).evaluate(x, 0 * x, 0.0).forces
    scale = np.abs(f).max()
    assert np.abs(f.sum(axis=0)).max() <= 1e-12 * scale
    assert np.abs(np.cross(x, f).sum(axis=0)).max() <= 1e-12 * scale


def test_strain_rate_damping_is_minus_beta_k_v():
    mat = _material(damping_strain=0.01)
    model, x0 = _sheet(mat, nx=2, ny=2)
    rng = np.random.default_rng(4)
    x = x0 + rng.normal(scale=0.003, size=x0.shape)
    v = rng.normal(size=x0.shape)
    damped = MembraneForce(model, projected=True).evaluate(x, v, 0.0, jacobian=True)
    elastic = MembraneForce(model, projected=True).evaluate(x, 0 * v, 0.0, jacobian=True)
    k = -elastic.dfdx.toarray()
    assert np.allclose(damped.forces - elastic.forces, (-0.01 * k @ v.ravel()).reshape(v.shape),
                       atol=1e-12 * np.abs(k).max())
    assert np.allclose(damped.dfdv.toarray(), -0.01 * k)
    # Rigid translation velocity is not damped.
    drift = MembraneForce(model).evaluate(x, np.ones_like(v), 0.0).forces - elastic.forces
    assert np.abs(drift).max() <= 1e-9 * np.abs(k).max()


def test_piecewise_linear_curve_reproduced_in_uniaxial_stretch():
    mat = _curve_material()
    mat = Material(**{**mat.__dict__, "poisson_warp_weft": 0.0})
    model = build_cloth_model(np.array([[0, 0], [1, 0], [0, 1.0]]), np.array([[0, 1, 2]]), mat)
    term = MembraneForce(model)
    curve = mat.curve_warp
    for strain in (-0.03, 0.01, 0.02, 0.04, 0.08):
        x = np.array([[0, 0, 0], [1 + strain, 0, 0], [0, 1, 0.0]])
        f = term.evaluate(x, 0 * x, 0.0).forces
        # Homogeneous uniaxial state of a unit right triangle: f1 = -A P grad(N1) = -(N/2, 0).
        assert -2 * f[1, 0] == pytest.approx(float(curve.value(strain)), rel=1e-9)
        assert np.abs(f[:, 1]).max() <= 1e-12 * np.abs(f).max()
        assert np.abs(f[2]).max() <= 1e-12 * np.abs(f).max()
