"""Hinge bending: exact Jacobian, invariances, direction law, analytic cylinder energies."""

from __future__ import annotations

import numpy as np
import pytest

from efabric.physics.forces.bending import BendingForce, mirror_points
from efabric.physics.grid import rectangle_mesh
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


def cylinder(x2d, radius, along):
    """Roll flat points onto a cylinder curving along `along` ('x' or 'y')."""
    s, other = (x2d[:, 0], x2d[:, 1]) if along == "x" else (x2d[:, 1], x2d[:, 0])
    a = s / radius
    out = np.zeros((len(x2d), 3))
    out[:, 0 if along == "x" else 1] = radius * np.sin(a)
    out[:, 1 if along == "x" else 0] = other
    out[:, 2] = radius * (1 - np.cos(a))
    return out


@pytest.mark.parametrize("along, warp_angle", [("x", 0.0), ("y", 0.0), ("x", 0.5), ("y", 1.1)])
def test_cylinder_energy_follows_the_direction_law(along, warp_angle):
    """On a right-diagonal mesh a cylinder about a mesh axis bends only the edges across it."""
    b1, b2, b45 = 2e-6, 1e-6, 0.8e-6
    material = fabric(b1, b2, b45)
    warp = (np.cos(warp_angle), np.sin(warp_angle))
    verts, tris = rectangle_mesh(0.3, 0.2, 6, 4, "right")
    model = build_cloth_model(verts, tris, material, warp=warp)
    radius = 0.4
    x = cylinder(verts, radius, along)
    energy = BendingForce(model).evaluate(x, x, 0.0).energy
    # bending direction (the beam axis) measured from the warp
    theta = (0.0 if along == "x" else np.pi / 2) - warp_angle
    c, s = np.cos(theta), np.sin(theta)
    rigidity = 1.0 / (c**4 / b1 + (4 / b45 - 1 / b1 - 1 / b2) * s**2 * c**2 + s**4 / b2)
    # vertices at arc length i*h: consecutive chords turn by h/R
    h = 0.3 / 6 if along == "x" else 0.2 / 4
    angle = h / radius
    count_lines = 6 - 1 if along == "x" else 4 - 1
    width = 0.2 if along == "x" else 0.3
    expected = count_lines * 0.5 * rigidity * width / h * angle**2
    assert energy == pytest.approx(expected, rel=1e-10)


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
