"""Rate-independent shear hysteresis: a friction element in parallel with the membrane's shear.

Yarn friction at the crossings is modelled per triangle as a Jenkins (elastic-perfectly-plastic)
element on the Green shear strain gamma12 of the strain rosette (membrane.py): a stick spring of
stiffness k = F / STICK_STRAIN in series with a slider of slip force F (material.shear_friction,
N/m), so the friction shear force is tau = clip(k (gamma - s), -F, F) with s the slip committed
at the last accepted load step. For a fixed s this is the gradient of the convex energy
psi = k (gamma - s)^2 / 2 while sticking, F |gamma - s| - F^2 / (2 k) while slipping, so static
solvers treat it as a conservative term within a step (backward-Euler return mapping); after each
accepted step the caller commits s = gamma - tau / k (`committed`). A cycle between +-phi_max
slipping at both ends gives a loop of width 2 F (KES 2HG and 2HG5 alike).
"""

from __future__ import annotations

import numpy as np

from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.membrane import rosette_matrices
from efabric.physics.model import ClothModel
from efabric.physics.sparse import BlockPattern

STICK_STRAIN = 1e-3  # shear strain (rad) the stick spring takes to reach the slip force
_EDGE_A = np.array([0, 1, 2])
_EDGE_B = np.array([1, 2, 0])
# incidence of edge k = (A_k -> B_k) on the triangle's vertices: +1 at B_k, -1 at A_k
_INCIDENCE = np.eye(3)[_EDGE_B] - np.eye(3)[_EDGE_A]


def jenkins_law(gamma: np.ndarray, slip: np.ndarray, limit: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Friction shear force tau (N/m), its tangent d tau / d gamma and the energy density (J/m^2)."""
    k = limit / STICK_STRAIN
    rel = gamma - slip
    tau = np.clip(k * rel, -limit, limit)
    stick = np.abs(k * rel) <= limit
    energy = np.where(stick, 0.5 * k * rel * rel, limit * np.abs(rel) - 0.5 * limit * STICK_STRAIN)
    return tau, np.where(stick, k, 0.0), energy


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
                      slip: np.ndarray, limit: np.ndarray, want_hessian: bool):
    """Per triangle: energy (m,), gradients dW/dx (m, 3, 3), Hessian blocks (m, 9, 9) or None."""
    gamma, g = shear_strain(x, tris, l2, rinv)
    tau, tangent, psi = jenkins_law(gamma, slip, limit)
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
        self.slip = np.zeros(len(self.tris)) if slip is None else np.array(slip, dtype=float)
        self.pattern = BlockPattern(self.tris, model.n_vertices)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        energy, grad, hess = friction_elements(np.asarray(x, dtype=float), self.tris, self.l2, self.rinv,
                                               self.area, self.slip, self.limit, jacobian)
        forces = np.zeros((self.model.n_vertices, 3))
        np.add.at(forces, self.tris.ravel(), -grad.reshape(-1, 3))
        result = ForceResult(forces, energy=float(energy.sum()))
        if jacobian:
            result.dfdx = -self.pattern.assemble(hess)
        return result

    def committed(self, x: np.ndarray) -> np.ndarray:
        """The slip after accepting positions x: s = gamma - tau / k (unchanged where F = 0)."""
        gamma, _ = shear_strain(np.asarray(x, dtype=float), self.tris, self.l2, self.rinv)
        tau, _, _ = jenkins_law(gamma, self.slip, self.limit)
        k = self.limit / STICK_STRAIN
        return np.where(k > 0, gamma - tau / np.where(k > 0, k, 1.0), self.slip)
