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


class Wind:
    """Normal drag on each triangle, f = 1/2 rho_air C_d A |u_n| u_n n, one third to each vertex.

    u_n = n . (w - mean vertex velocity); `velocity` is a 3-vector (m/s) or a function of time.
    Only dfdv is returned (the dependence on the triangle's orientation is left out).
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
        area_normal = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        area = np.linalg.norm(area_normal, axis=1)
        normal = area_normal / np.maximum(area, 1e-300)[:, None]
        un = np.einsum("mi,mi->m", normal, w - v[self.triangles].mean(axis=1))
        per_vertex = (self.factor * area * np.abs(un) * un / 3.0)[:, None] * normal
        forces = np.zeros((self.n, 3))
        for c in range(3):
            forces[:, c] = np.bincount(self.triangles.ravel(), np.repeat(per_vertex[:, c], 3), self.n)
        result = ForceResult(forces)
        if jacobian:
            # d f_i / d v_j = -(rho C_d A |u_n| / 9) n n^T for every vertex pair of a triangle.
            nn = np.einsum("mi,mj->mij", normal, normal) * (-2.0 * self.factor * area * np.abs(un)
                                                              / 9.0)[:, None, None]
            result.dfdv = self.pattern.assemble(np.tile(nn, (1, 3, 3)))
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
