"""BendingForce: the hinge bending ForceTerm (energy, forces, Jacobian)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from efabric.errors import PatternError
from efabric.physics.forces.base import ForceResult
from efabric.physics.forces.bending.clamp import clamp_hinges
from efabric.physics.forces.bending.kernels import (
    hinge_curvature_terms,
    hinge_forces,
    hinge_gradients,
    patch_terms,
    rosette_curvatures,
)
from efabric.physics.forces.bending.plate import plate_law
from efabric.physics.forces.bending.rosette import curvature_maps
from efabric.physics.model import ClothModel
from efabric.physics.sparse import BlockPattern


def _hinge_gradients(x: np.ndarray, hinges: np.ndarray, grads: np.ndarray) -> np.ndarray:
    """hinge_gradients, with NaN angles where a hinge has collapsed (a zero-length edge or a
    zero-area wing, as in a diverging trial step with damping or density of 1e30): the Numba kernel
    raises ZeroDivisionError there, which must reach the solver as non-finite forces instead."""
    try:
        return hinge_gradients(x, hinges, grads)
    except ZeroDivisionError:
        grads[:] = np.nan
        return np.full(len(hinges), np.nan)


class BendingForce:
    """Hinge bending with rosette curvature (ForceTerm), exact forces and Jacobian (docs/bending.md).

    clamped_edges (k, 2) are held by clamp_points (k, 3) or a function of time giving them (`mirror_points`);
    psd=True drops moment * d2theta from the Jacobian (Gauss-Newton, negative semi-definite).
    """

    def __init__(
        self,
        model: ClothModel,
        *,
        clamped_edges: np.ndarray | None = None,
        clamp_points: np.ndarray | Callable[[float], np.ndarray] | None = None,
        psd: bool = False,
    ):
        self.n = model.n_vertices
        self.psd = psd
        ghost = np.zeros((0, 4), dtype=np.int64)
        ghost_tri = np.zeros(0, dtype=np.int64)
        if clamped_edges is not None and len(clamped_edges):
            if clamp_points is None:
                raise PatternError("clamped edges need clamp points")
            ghost, ghost_tri = clamp_hinges(model, np.asarray(clamped_edges, dtype=np.int64))
        self.clamp_points = clamp_points
        self.n_ghost = len(ghost)
        self.hinges = np.concatenate([model.hinges, ghost]).astype(np.int64)
        hinge_tris = np.concatenate([model.hinge_triangles,
                                     np.column_stack([ghost_tri, np.full(len(ghost_tri), -1)])])
        self.laws = [plate_law(material) for material in model.materials]
        self.tri_material = model.tri_material
        self.area = model.rest_areas()
        self.tri_hinges, self.cmap, self.slots, patch = curvature_maps(model, self.hinges, hinge_tris,
                                                                       self.laws)
        # Clamp points carry nothing: map them onto a real vertex of their patch.
        self.pattern = BlockPattern(np.where(patch < self.n, patch, patch[:, :1]), self.n)
        # each hinge's Hessian goes through the patch of one of its triangles
        t, i = np.nonzero(self.tri_hinges >= 0)
        self.home = np.zeros((len(self.hinges), 2), dtype=np.int64)
        self.home[self.tri_hinges[t, i]] = np.column_stack([t, i])

    def _ghost_positions(self, t: float) -> np.ndarray:
        if self.n_ghost == 0:
            return np.zeros((0, 3))
        pts = self.clamp_points(t) if callable(self.clamp_points) else self.clamp_points
        return np.asarray(pts, dtype=float).reshape(self.n_ghost, 3)

    def curvatures(self, x: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Curvature tensors (m, 3) = (k_11, k_22, k_12) in 1/m of the triangles at positions x (n, 3)."""
        xa = np.concatenate([np.asarray(x, dtype=float), self._ghost_positions(t)])
        theta = _hinge_gradients(xa, self.hinges, np.zeros((len(self.hinges), 4, 3)))
        return rosette_curvatures(theta, self.tri_hinges, self.cmap)

    def _moments(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Energy density (m,), moments (m, 3) and tangents (m, 3, 3) per triangle."""
        w = np.zeros(len(kappa))
        moment = np.zeros_like(kappa)
        tangent = np.zeros((len(kappa), 3, 3))
        for mi, law in enumerate(self.laws):
            sel = self.tri_material == mi
            w[sel], moment[sel], tangent[sel] = law.evaluate(kappa[sel])
        return w, moment, tangent

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        xa = np.concatenate([np.asarray(x, dtype=float), self._ghost_positions(t)])
        grads = np.zeros((len(self.hinges), 4, 3))
        theta = _hinge_gradients(xa, self.hinges, grads)
        if not np.all(np.isfinite(theta)):  # a collapsed hinge has no angle: the solver halves its step
            return ForceResult(np.full((self.n, 3), np.nan), None, None, float("nan"))
        kappa = rosette_curvatures(theta, self.tri_hinges, self.cmap)
        w, moment, tangent = self._moments(kappa)
        energy = float(np.sum(self.area * w))
        forces = np.zeros((self.n, 3))
        hinge_moment = hinge_forces(self.hinges, self.tri_hinges, self.cmap, self.area, moment, grads,
                                     self.n, forces)
        dfdx = None
        if jacobian:
            coupling = self.area[:, None, None] * np.einsum("mki,mkl,mlj->mij", self.cmap, tangent, self.cmap)
            data = np.zeros(self.pattern.nnz)
            patch_terms(grads, self.hinges, self.tri_hinges, self.slots, self.pattern.slots, self.n,
                         coupling, data)
            if not self.psd:
                hinge_curvature_terms(xa, self.hinges, self.home, self.slots, self.pattern.slots, self.n,
                                       hinge_moment, data)
            dfdx = self.pattern.matrix(data)
        return ForceResult(forces, dfdx, None, energy)
