"""Rate-independent shear hysteresis: a friction element in parallel with the membrane's shear.

Yarn friction at the crossings is modelled per triangle as a Jenkins (elastic-plastic) element
on the engineering shear strain gamma12 of the strain rosette (membrane.py): a stick spring of
stiffness k in series with a slider whose slip force grows with the shear, F(gamma) = F0 + F1
|gamma| (material.shear_friction F0 and shear_friction_growth F1, N/m: sheared yarns press
harder on each other at the crossings, which is why KES 2HG5 exceeds 2HG). The friction shear
force is tau = clip(k (gamma - s), -F(gamma), F(gamma)) with s the slip committed at the last
accepted load step. For a fixed s, tau is a function of gamma alone and so the derivative of an
energy psi(gamma), which static solvers use within a step (backward-Euler return mapping); after
each accepted step the caller commits s = gamma - tau / k (`committed`). A KES cycle between
+-8 deg that slips at both ends has the loop width 2 F(tan phi) at angle phi: 2HG = 2 F(tan 0.5
deg), 2HG5 = 2 F(tan 5 deg).
"""

from __future__ import annotations

import numpy as np

from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.membrane import rosette_matrices
from efabric.physics.model import ClothModel
from efabric.physics.sparse import BlockPattern

STICK_STRAIN = 1e-3  # shear strain (rad) the stick spring takes to reach the slip force at 0.5 deg
_STICK_REFERENCE = float(np.tan(np.radians(0.5)))  # KES's first measuring angle, as engineering shear
_EDGE_A = np.array([0, 1, 2])
_EDGE_B = np.array([1, 2, 0])
# incidence of edge k = (A_k -> B_k) on the triangle's vertices: +1 at B_k, -1 at A_k
_INCIDENCE = np.eye(3)[_EDGE_B] - np.eye(3)[_EDGE_A]


def stick_stiffness(limit: np.ndarray, growth: np.ndarray) -> np.ndarray:
    """Stick spring k = F(tan 0.5 deg) / STICK_STRAIN, N/m per unit shear (k > F1 keeps the stick range)."""
    return (limit + growth * _STICK_REFERENCE) / STICK_STRAIN


def jenkins_law(gamma: np.ndarray, slip: np.ndarray, limit: np.ndarray, growth: np.ndarray | float = 0.0
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Friction shear force tau (N/m), its tangent d tau / d gamma and the energy density (J/m^2).

    The element sticks for gamma in [lo, hi], where k (gamma - s) = -F(gamma) and +F(gamma) (one
    root each: k > F1); beyond, tau = +-F(gamma) and psi adds the integral of F, P = F0 g + F1 g|g|/2.
    """
    growth = np.broadcast_to(np.asarray(growth, dtype=float), np.shape(limit))
    active = (limit > 0) | (growth > 0)
    k = np.where(active, stick_stiffness(limit, growth), 1.0)  # inactive elements are zeroed below
    a, b = k * slip + limit, k * slip - limit
    hi = np.where(a >= 0, a / (k - growth), a / (k + growth))
    lo = np.where(b <= 0, b / (k - growth), b / (k + growth))

    def spring(g):
        return 0.5 * k * (g - slip) ** 2

    def integral(g):
        return limit * g + 0.5 * growth * g * np.abs(g)

    bound = limit + growth * np.abs(gamma)
    sign = np.sign(gamma)
    above, below = gamma > hi, gamma < lo
    tau = np.where(above, bound, np.where(below, -bound, k * (gamma - slip)))
    tangent = np.where(above, growth * sign, np.where(below, -growth * sign, k))
    energy = np.where(above, spring(hi) + integral(gamma) - integral(hi),
                      np.where(below, spring(lo) - integral(gamma) + integral(lo), spring(gamma)))
    return tuple(np.where(active, q, 0.0) for q in (tau, tangent, energy))


def shear_strain(x: np.ndarray, tris: np.ndarray, l2: np.ndarray, rinv: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Green shear strain gamma12 per triangle (m,) and its gradient to the corners (m, 3, 3)."""
    d = x[tris[:, _EDGE_B]] - x[tris[:, _EDGE_A]]  # (m, edge, xyz)
    eps = (np.einsum("mkc,mkc->mk", d, d) - l2) / (2.0 * l2)
    w = rinv[:, 2, :] / l2  # d gamma / d eps_k, divided by L_k^2
    gamma = np.einsum("mk,mk->m", rinv[:, 2, :], eps)
    grad = np.einsum("kp,mk,mkc->mpc", _INCIDENCE, w, d)
    return gamma, grad


def friction_elements(x: np.ndarray, tris: np.ndarray, l2: np.ndarray, rinv: np.ndarray, area: np.ndarray,
                      slip: np.ndarray, limit: np.ndarray, growth: np.ndarray, want_hessian: bool):
    """Per triangle: energy (m,), gradients dW/dx (m, 3, 3), Hessian blocks (m, 9, 9) or None."""
    gamma, g = shear_strain(x, tris, l2, rinv)
    tau, tangent, psi = jenkins_law(gamma, slip, limit, growth)
    grad = (area * tau)[:, None, None] * g
    if not want_hessian:
        return area * psi, grad, None
    gf = g.reshape(-1, 9)
    hess = (area * tangent)[:, None, None] * gf[:, :, None] * gf[:, None, :]
    # tau d^2 gamma / dx^2: sum_k (tau r_k / L_k^2) (C_k C_k^T) x I3
    w = (area * tau)[:, None] * rinv[:, 2, :] / l2
    cc = np.einsum("mk,kp,kq->mpq", w, _INCIDENCE, _INCIDENCE)
    hess += np.einsum("mpq,ab->mpaqb", cc, np.eye(3)).reshape(-1, 9, 9)
    return area * psi, grad, hess


class ShearFrictionForce:
    """ForceTerm of the friction elements; `slip` (m,) is the committed internal variable."""

    def __init__(self, model: ClothModel, slip: np.ndarray | None = None):
        self.model = model
        self.tris = np.ascontiguousarray(model.triangles, dtype=np.int64)
        self.l2, self.rinv = rosette_matrices(model.rest_tri_uv)
        self.area = model.rest_areas()
        self.limit = np.array([m.shear_friction for m in model.materials])[model.tri_material]
        self.growth = np.array([m.shear_friction_growth for m in model.materials])[model.tri_material]
        self.slip = np.zeros(len(self.tris)) if slip is None else np.array(slip, dtype=float)
        self.pattern = BlockPattern(self.tris, model.n_vertices)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        energy, grad, hess = friction_elements(np.asarray(x, dtype=float), self.tris, self.l2, self.rinv,
                                               self.area, self.slip, self.limit, self.growth, jacobian)
        forces = np.zeros((self.model.n_vertices, 3))
        np.add.at(forces, self.tris.ravel(), -grad.reshape(-1, 3))
        result = ForceResult(forces, energy=float(energy.sum()))
        if jacobian:
            result.dfdx = -self.pattern.assemble(hess)
        return result

    def committed(self, x: np.ndarray) -> np.ndarray:
        """The slip after accepting positions x: s = gamma - tau / k (unchanged without friction)."""
        gamma, _ = shear_strain(np.asarray(x, dtype=float), self.tris, self.l2, self.rinv)
        tau, _, _ = jenkins_law(gamma, self.slip, self.limit, self.growth)
        k = stick_stiffness(self.limit, self.growth)
        return np.where(k > 0, gamma - tau / np.where(k > 0, k, 1.0), self.slip)
