"""External loads and mass damping (E-Fabric section 3.1: w_d dy/dt, gravity, wind, dead loads).

All forces in N on the vertices; Jacobians vertex-major (3n, 3n), None where zero.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp

from efabric.physics.forces.base import ForceResult, ForceTerm
from efabric.physics.model import ClothModel
from efabric.physics.sparse import BlockPattern


class Gravity:
    """f_i = m_i g with lumped masses; energy -sum m_i g . x_i."""

    def __init__(self, model: ClothModel, g: Sequence[float] = (0.0, 0.0, -9.81)):
        self.weight = model.mass[:, None] * np.asarray(g, dtype=float)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        return ForceResult(self.weight.copy(), energy=-float(np.sum(self.weight * x)))


def vertex_damping(model: ClothModel) -> np.ndarray:
    """Per-vertex w_d (kg/s): the lumped sum of triangle mass times its material's damping_mass."""
    rate = np.array([m.damping_mass for m in model.materials])[model.tri_material]
    rho = np.array([m.areal_density for m in model.materials])[model.tri_material]
    per_tri = model.rest_areas() * rho * rate / 3.0
    return np.bincount(model.triangles.ravel(), weights=np.repeat(per_tri, 3),
                       minlength=model.n_vertices)


class MassDamping:
    """The paper's w_d term: f_i = -w_d,i v_i; w_d from the materials unless `rate` (1/s) is given."""

    def __init__(self, model: ClothModel, rate: float | None = None):
        self.coefficient = vertex_damping(model) if rate is None else rate * model.mass
        self.dfdv = sp.diags(np.repeat(-self.coefficient, 3), format="csr")

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        return ForceResult(-self.coefficient[:, None] * v, dfdv=self.dfdv if jacobian else None)


def _skew(a: np.ndarray) -> np.ndarray:
    """[a]_x (m, 3, 3) with [a]_x b = a x b, for rows a (m, 3)."""
    z = np.zeros(len(a))
    return np.stack([np.stack([z, -a[:, 2], a[:, 1]], -1), np.stack([a[:, 2], z, -a[:, 0]], -1),
                     np.stack([-a[:, 1], a[:, 0], z], -1)], axis=1)


class Wind:
    """Normal drag on each triangle, F = 1/2 rho_air C_d |s| s N / |N|^2, one third to each vertex.

    N = 1/2 (x1 - x0) x (x2 - x0) is the area vector and s = N . (w - mean vertex velocity), so
    |F| = 1/2 rho C_d A u_n^2 along the normal; `velocity` is a 3-vector (m/s) or a function of time.
    """

    def __init__(self, model: ClothModel, velocity: Sequence[float] | Callable[[float], np.ndarray],
                 drag_coefficient: float = 1.0, air_density: float = 1.2):
        self.triangles = model.triangles
        self.n = model.n_vertices
        self.velocity = velocity
        self.factor = 0.5 * air_density * drag_coefficient
        self.pattern = BlockPattern(model.triangles, model.n_vertices)

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        w = np.asarray(self.velocity(t) if callable(self.velocity) else self.velocity, dtype=float)
        p = x[self.triangles]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        big_n = 0.5 * np.cross(e1, e2)
        q = np.maximum(np.einsum("mi,mi->m", big_n, big_n), 1e-300)
        u = w - v[self.triangles].mean(axis=1)
        s = np.einsum("mi,mi->m", big_n, u)
        c = self.factor / 3.0  # per vertex
        per_vertex = (c * np.abs(s) * s / q)[:, None] * big_n
        forces = np.zeros((self.n, 3))
        for k in range(3):
            forces[:, k] = np.bincount(self.triangles.ravel(), np.repeat(per_vertex[:, k], 3), self.n)
        result = ForceResult(forces)
        if jacobian:
            # dF/du = 2 c |s| N N^T / q; u depends on each vertex velocity with weight -1/3.
            nn = np.einsum("mi,mj->mij", big_n, big_n)
            dfdu = (2.0 * c * np.abs(s) / q)[:, None, None] * nn
            result.dfdv = self.pattern.assemble(np.tile(-dfdu / 3.0, (1, 3, 3)))
            # dF/dN = c |s| (2 N u^T + s I - 2 s N N^T / q) / q, and dN/dx_j = 1/2 [a_j]_x.
            eye = np.eye(3)[None]
            dfdn = (c * np.abs(s) / q)[:, None, None] * (
                2.0 * np.einsum("mi,mj->mij", big_n, u) + s[:, None, None] * eye
                - (2.0 * s / q)[:, None, None] * nn)
            arms = [0.5 * (e2 - e1), -0.5 * e2, 0.5 * e1]  # dN/dx_j = [arm_j]_x
            cols = [dfdn @ _skew(a) for a in arms]
            result.dfdx = self.pattern.assemble(np.tile(np.concatenate(cols, axis=2), (1, 3, 1)))
        return result


class PointLoads:
    """Dead loads: constant forces (k, 3) N on vertices `indices`; energy -sum F . x."""

    def __init__(self, indices: Sequence[int], forces: np.ndarray):
        self.indices = np.asarray(indices, dtype=np.int64)
        self.loads = np.broadcast_to(np.asarray(forces, dtype=float), (len(self.indices), 3))

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        forces = np.zeros_like(x, dtype=float)
        np.add.at(forces, self.indices, self.loads)
        return ForceResult(forces, energy=-float(np.sum(self.loads * x[self.indices])))


class ScaledForce:
    """A force term times a factor (forces, Jacobians, energy); load continuation sets `factor`."""

    def __init__(self, term: ForceTerm, factor: float = 1.0):
        self.term = term
        self.factor = factor

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        r = self.term.evaluate(x, v, t, jacobian)
        s = self.factor
        return ForceResult(
            s * r.forces,
            None if r.dfdx is None else s * r.dfdx,
            None if r.dfdv is None else s * r.dfdv,
            s * r.energy,
        )
