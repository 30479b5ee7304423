"""Rosette hinge bending: exact Jacobian, invariances, mesh-independent curvature, direction law."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.errors import MaterialError
from efabric.lab.specimens import annulus_mesh, strip_mesh
from efabric.physics.forces.bending import BendingForce, mirror_points, plate_law
from efabric.physics.grid import rectangle_mesh, roll_onto_cylinder
from efabric.physics.material import Material, PiecewiseLinearCurve
from efabric.physics.model import build_cloth_model


def fabric(b_warp=2e-6, b_weft=1e-6, b_bias=0.8e-6, **extra) -> Material:
    return Material(name="test", areal_density=0.2, thickness=5e-4, stretch_warp=1000.0,
                    stretch_weft=800.0, shear=50.0, poisson_warp_weft=0.3, bending_warp=b_warp,
                    bending_weft=b_weft, bending_bias=b_bias, **extra)


def sheet(material: Material, nx=3, ny=3, warp=(1.0, 0.0), pattern="alternating"):
    verts, tris = rectangle_mesh(0.3, 0.2, nx, ny, pattern)
    model = build_cloth_model(verts, tris, material, warp=warp)
    return model, np.column_stack([verts, np.zeros(len(verts))])


def bumpy(x, seed=1, amp=0.02):
    rng = np.random.default_rng(seed)
    return x + amp * rng.normal(size=x.shape)


def fd_jacobian(term, x, eps=1e-7):
    n = x.size
    jac = np.zeros((n, n))
    for k in range(n):
        xp, xm = x.copy().ravel(), x.copy().ravel()
        xp[k] += eps
        xm[k] -= eps
        fp = term.evaluate(xp.reshape(x.shape), x * 0, 0.0).forces.ravel()
        fm = term.evaluate(xm.reshape(x.shape), x * 0, 0.0).forces.ravel()
        jac[:, k] = (fp - fm) / (2 * eps)
    return jac


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


MOMENT = PiecewiseLinearCurve((0.0, 2.0, 10.0), (0.0, 6e-6, 1.0e-5))


@pytest.mark.parametrize("material", [fabric(), fabric(moment_warp=MOMENT)], ids=["linear", "curve"])
def test_jacobian_matches_finite_differences(material):
    model, x = sheet(material, warp=(0.6, 0.8))
    edges = np.array([[0, 1], [1, 2]])  # boundary edges on the x = 0 side
    clamp = mirror_points(model, edges, x)
    term = BendingForce(model, clamped_edges=edges, clamp_points=clamp)
    xb = bumpy(x)
    jac = term.evaluate(xb, xb * 0, 0.0, jacobian=True).dfdx.toarray()
    ref = fd_jacobian(term, xb)
    assert np.abs(jac - ref).max() < 1e-6 * np.abs(ref).max()
    assert np.abs(jac - jac.T).max() < 1e-9 * np.abs(ref).max()


@pytest.mark.parametrize("material, tol", [(fabric(), 1e-7), (fabric(moment_weft=MOMENT), 1e-6)],
                         ids=["linear", "curve"])
def test_forces_are_the_energy_gradient(material, tol):
    model, x = sheet(material)
    term = BendingForce(model)
    xb = bumpy(x, seed=3)
    f = term.evaluate(xb, xb * 0, 0.0).forces.ravel()
    eps = 1e-7
    for k in range(0, xb.size, 5):
        xp, xm = xb.ravel().copy(), xb.ravel().copy()
        xp[k] += eps
        xm[k] -= eps
        de = term.evaluate(xp.reshape(xb.shape), xb, 0).energy
        de -= term.evaluate(xm.reshape(xb.shape), xb, 0).energy
        assert -de / (2 * eps) == pytest.approx(f[k], rel=tol, abs=1e-7 * np.abs(f).max())


def test_psd_option_keeps_forces_and_is_semidefinite():
    model, x = sheet(fabric())
    xb = bumpy(x, seed=4, amp=0.05)
    exact = BendingForce(model).evaluate(xb, xb, 0.0, jacobian=True)
    gn = BendingForce(model, psd=True).evaluate(xb, xb, 0.0, jacobian=True)
    assert np.allclose(exact.forces, gn.forces)
    assert np.linalg.eigvalsh(gn.dfdx.toarray()).max() < 1e-12


def test_flat_and_rigid_motions_give_zero_force():
    model, x = sheet(fabric())
    term = BendingForce(model)
    rot = rotation((1, 2, 3), 0.7)
    flat = x @ rot.T + np.array([0.3, -1.0, 2.0])
    assert np.abs(term.evaluate(flat, flat, 0.0).forces).max() < 1e-15
    xb = bumpy(x)
    f = term.evaluate(xb, xb, 0.0).forces
    moved = term.evaluate(xb @ rot.T + 5.0, xb, 0.0).forces
    assert np.allclose(moved, f @ rot.T, atol=1e-12 * np.abs(f).max())


def test_internal_forces_conserve_momentum():
    model, x = sheet(fabric(), nx=4, ny=3)
    xb = bumpy(x, seed=7, amp=0.05)
    f = BendingForce(model).evaluate(xb, xb, 0.0).forces
    scale = np.abs(f).max()
    assert scale > 0
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * scale
    assert np.abs(np.cross(xb, f).sum(axis=0)).max() < 1e-12 * scale


@pytest.mark.parametrize("mesh, tol", [("right", 1e-9), ("alternating", 0.13), ("rotated-30", 0.05),
                                       ("delaunay", 0.05)])
@pytest.mark.parametrize("angle", [0.0, 0.4, np.pi / 4, 1.3])
def test_cylinder_energy_is_the_plate_energy_on_any_mesh(mesh, tol, angle):
    """Interior triangles store the plate energy of the cylinder's curvature (c^2, s^2, cs)/R;
    on parallelogram pairs each triangle reads that curvature exactly."""
    if mesh in ("right", "alternating"):
        verts, tris = rectangle_mesh(0.3, 0.2, 12, 8, mesh)
    else:
        rotated = mesh == "rotated-30"
        verts, tris = strip_mesh(0.3, 0.2, 12, 8, 30.0) if rotated else annulus_mesh(0.15, 0.05, 0.02)
    model = build_cloth_model(verts, tris, fabric(1e-6, 1e-6, 1e-6), warp=(0.6, 0.8))
    term = BendingForce(model)
    radius = 0.5
    x = roll_onto_cylinder(verts - verts.mean(axis=0), radius, angle)
    kappa = term.curvatures(x)
    inner = np.all(term.tri_hinges >= 0, axis=1)
    warp = np.arctan2(0.8, 0.6)
    c, s = np.cos(angle - warp), np.sin(angle - warp)
    expected = np.array([c * c, s * s, c * s]) / radius
    assert inner.sum() > 0.5 * len(tris)
    law = plate_law(model.materials[0])
    area = model.rest_areas()[inner]
    stored = np.sum(area * law.evaluate(kappa[inner])[0])
    assert stored == pytest.approx(law.evaluate(expected[None])[0][0] * area.sum(), rel=max(tol, 1e-3))
    if mesh == "right":
        assert np.abs(kappa[inner] - expected).max() < 2e-3 / radius


def held_strip(law, theta: float, moment: float) -> float:
    """Bending curvature k_nn of a strip at theta under `moment` per unit width, its sections held
    from twisting (k_nt = 0) and free across (M_tt = 0): Newton on the plate law itself."""
    c, s = np.cos(theta), np.sin(theta)
    along = np.array([c * c, s * s, c * s])  # (k11, k22, k12) of a unit k_nn
    across = np.array([s * s, c * c, -c * s])  # of a unit k_tt
    basis = np.column_stack([along, across])
    q = np.zeros(2)
    for _ in range(40):
        _, m, tangent = law.evaluate((basis @ q)[None])
        residual = basis.T @ m[0] - [moment, 0.0]
        q = q - np.linalg.solve(basis.T @ tangent[0] @ basis, residual)
    return float(q[0])


TRIPLES = [(2e-6, 1e-6, 0.8e-6), (1e-6, 1e-6, 1e-6), (6.6e-5, 7.2e-5, 2.3e-5), (1e-6, 1.2e-6, 2.6e-6),
           (1e-6, 1e-6, 50e-6), (9.917e-6, 2.6149e-6, 10.2171e-6), (12e-6, 1e-6, 0.3e-6)]


@pytest.mark.parametrize("b", TRIPLES, ids=["aniso", "iso", "soft-bias", "stiff-bias", "bias-50x",
                                            "feng-l260", "warp-12x"])
def test_held_strip_follows_the_direction_law(b):
    """Every positive (B1, B2, B45) gives a positive-definite plate whose held strips have B1, B45,
    B2 at 0, 45, 90 deg and the law's B(theta) between."""
    material = fabric(*b)
    law = plate_law(material)
    assert np.all(np.linalg.eigvalsh(law.stiffness()) > 0)
    for theta, expected in ((0.0, b[0]), (np.pi / 4, b[2]), (np.pi / 2, b[1])):
        assert 1e-5 / held_strip(law, theta, 1e-5) == pytest.approx(expected, rel=1e-9)
    for theta in np.linspace(0.0, np.pi / 2, 7):
        assert 1e-5 / held_strip(law, theta, 1e-5) == pytest.approx(float(material.bending_rigidity(theta)),
                                                                      rel=1e-9)


def test_held_bias_strip_follows_the_bias_curve():
    """With moment curves, a held 45 deg strip under M bends by the bias curve's curvature at M."""
    warp = PiecewiseLinearCurve((0.0, 50.0, 200.0), (0.0, 1e-4, 1.5e-4))
    bias = PiecewiseLinearCurve((0.0, 80.0, 300.0), (0.0, 0.9e-4, 1.4e-4))
    material = fabric(2e-6, 1e-6, 1.1e-6, moment_warp=warp, moment_bias=bias)
    law = plate_law(material)
    assert law.components[2].curve is not None
    def curvature(curve, m):  # the curve's inverse, continued with its last segment
        if m <= curve.y[-1]:
            return float(np.interp(m, curve.y, curve.x))
        return curve.x[-1] + (m - curve.y[-1]) * (curve.x[-1] - curve.x[-2]) / (curve.y[-1] - curve.y[-2])

    for m in (2e-5, 1.2e-4, 1.6e-4):
        assert held_strip(law, np.pi / 4, m) == pytest.approx(curvature(bias, m), rel=1e-9)
        assert held_strip(law, 0.0, m) == pytest.approx(curvature(warp, m), rel=1e-9)


def test_curves_with_a_bias_near_the_warp_plus_weft_are_refused():
    curve = PiecewiseLinearCurve((0.0, 100.0), (0.0, 1e-4))
    plate_law(fabric(1e-6, 1e-6, 1.8e-6, moment_warp=curve))
    with pytest.raises(MaterialError, match="bending Poisson ratio"):
        plate_law(fabric(1e-6, 1e-6, 1.95e-6, moment_warp=curve))


def test_clamp_is_the_full_spring_on_half_the_dual_length():
    """A clamped strip whose first cell is tilted by a: energy 0.5 (2B/h) a^2 per unit width."""
    verts, tris = rectangle_mesh(0.1, 0.05, 2, 1, "right")
    model = build_cloth_model(verts, tris, fabric(1e-6, 1e-6, 1e-6))
    x = np.column_stack([verts, np.zeros(len(verts))])
    edges = np.array([[0, 1]])
    term = BendingForce(model, clamped_edges=edges, clamp_points=mirror_points(model, edges, x))
    a, h = 0.1, 0.05
    bent = x.copy()
    s = bent[:, 0].copy()
    bent[:, 0] = np.minimum(s, h) * np.cos(a) + np.maximum(s - h, 0) * np.cos(a)
    bent[:, 2] = -np.minimum(s, h) * np.sin(a) - np.maximum(s - h, 0) * np.sin(a)
    # first cell and second cell both tilted by a: only the clamp hinge bends
    assert term.evaluate(bent, bent, 0.0).energy == pytest.approx(0.5 * 2e-6 / h * 0.05 * a**2, rel=1e-12)
