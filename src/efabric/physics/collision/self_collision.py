"""Cloth against itself: vertex-triangle repulsion (a penalty ForceTerm with its Jacobian) and
CCD-based inelastic impulses after each step (Bridson, Fedkiw & Anderson 2002)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from efabric.physics.collision.self_kernels import apply_impulses, vf_ccd, vf_proximity
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult
from efabric.physics.model import ClothModel

MAX_PASSES = 8  # CCD-impulse rounds per step before giving up (remaining crossings are counted)


class SelfCollider:
    """Keeps cloth layers `thickness` m apart. As a ForceTerm: repulsion k (h - d) along the
    pair's separation for vertex-triangle pairs closer than h. As a CollisionHandler: end_step
    finds vertices crossing triangles during the step and stops them with inelastic impulses.

    stiffness (N/m) defaults to 1000 times the weight of a mean vertex per thickness.
    """

    def __init__(self, model: ClothModel, thickness: float = 4e-3, stiffness: float | None = None):
        self.tris = np.ascontiguousarray(model.triangles, dtype=np.int64)
        self.n = model.n_vertices
        self.thickness = float(thickness)
        mean_mass = float(np.mean(model.mass))
        self.stiffness = 1000.0 * mean_mass * 9.81 / thickness if stiffness is None else float(stiffness)
        inv = np.where(model.mass > 0, 1.0 / np.maximum(model.mass, 1e-300), 0.0)
        self.inv_mass = np.where(model.fixed, 0.0, inv)
        self.stats = {"impulses": 0, "unresolved": 0, "pairs": 0}
        self._frozen = None
        self._ignored = np.zeros(self.n, dtype=bool)

    def ignore(self, vertices: np.ndarray) -> None:
        """Leave out pairs of `vertices` and of triangles touching them (open seams, whose partners
        must be allowed to meet)."""
        self._ignored[:] = False
        self._ignored[np.asarray(vertices, dtype=np.int64)] = True

    # -- ForceTerm -----------------------------------------------------------------------------
    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        """Penalty force f = k (h - d) n on the vertex, -w_i of it on the triangle's corners.

        The pairs, their weights and normals are those found by begin_step (or at x when none
        were), so the force is a smooth function of x within a step, as Newton needs."""
        if self._frozen is None:
            self._frozen = self._pairs(x, self.thickness)
        pv, pt, w, _, n = self._frozen
        idx = np.column_stack([pv, self.tris[pt]])  # (k, 4)
        coef = np.column_stack([np.ones(len(pv)), -w])  # (k, 4)
        d = np.einsum("ik,ikj,ij->i", coef, x[idx], n)  # signed gap along the pair's normal
        active = (d < self.thickness).astype(float)
        mag = self.stiffness * (self.thickness - d) * active
        forces = np.zeros((self.n, 3))
        np.add.at(forces, idx.ravel(), (coef[:, :, None] * (mag[:, None] * n)[:, None, :]).reshape(-1, 3))
        energy = float(0.5 * self.stiffness * np.sum(active * (self.thickness - d) ** 2))
        if not jacobian:
            return ForceResult(forces, None, None, energy)
        # d f_a / d x_b = -k c_a c_b n n^T for active pairs (n is held fixed over the step)
        nn = active[:, None, None] * n[:, :, None] * n[:, None, :]
        cc = coef[:, :, None, None, None] * coef[:, None, :, None, None]
        blocks = -self.stiffness * cc * nn[:, None, None]
        rows = (3 * idx[:, :, None, None, None] + np.arange(3)[None, None, None, :, None])
        cols = (3 * idx[:, None, :, None, None] + np.arange(3)[None, None, None, None, :])
        shape = blocks.shape
        dfdx = sp.coo_matrix((blocks.ravel(), (np.broadcast_to(rows, shape).ravel(),
                                               np.broadcast_to(cols, shape).ravel())),
                             shape=(3 * self.n, 3 * self.n)).tocsr()
        return ForceResult(forces, dfdx, None, energy)

    # -- CollisionHandler ----------------------------------------------------------------------
    def begin_step(self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints) -> None:
        """Find the pairs the repulsion acts on during this step: those within 2 thicknesses."""
        self._frozen = self._pairs(x, 2.0 * self.thickness)
        self.stats["pairs"] = len(self._frozen[0])

    def end_step(self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Impulses on approaching close pairs, then CCD rounds until no vertex crosses a triangle.

        Positions move by dt times the velocity change, so earlier corrections (the body's push-out)
        are kept."""
        x0 = np.ascontiguousarray(x_start, dtype=float)
        v = np.array(v_end, dtype=float)
        x1 = np.array(x_end, dtype=float)
        base = x1 - dt * v  # x_end = base + dt * v, whatever corrections made x_end
        pv, pt, w, _, n = self._pairs(x1, self.thickness)
        # close pairs: inelastic, the approaching relative normal velocity is removed
        self.stats["impulses"] += apply_impulses(v, self.inv_mass, pv, pt, self.tris, w, n, np.zeros(len(pv)))
        unresolved = 0
        for _ in range(MAX_PASSES):
            x1 = base + dt * v
            lo, hi = triangle_boxes(x0, self.tris, 1e-6, x1)
            h = SpatialHash(lo, hi)
            pv, pt, w, tc, n = self._kept(*vf_ccd(x0, x1, self.tris, h.lo, h.hi, h.cell, h.start,
                                                  h.items, 1e-7))
            if len(pv) == 0:
                unresolved = 0
                break
            # relative normal speed that leaves 10 % of the thickness at the end of the step
            p0 = x0[pv]
            q0 = np.einsum("ij,ijk->ik", w, x0[self.tris[pt]])
            gap = np.abs(np.einsum("ij,ij->i", p0 - q0, n))
            side = np.sign(np.einsum("ij,ij->i", p0 - q0, n))
            side[side == 0] = 1.0
            n = n * side[:, None]
            # x_end = base + dt v, and base differs from x_start where another handler moved points
            shift = base - x0
            rel = shift[pv] - np.einsum("ij,ijk->ik", w, shift[self.tris[pt]])
            target = (-(gap - 0.1 * self.thickness) - np.einsum("ij,ij->i", rel, n)) / dt
            acted = apply_impulses(v, self.inv_mass, pv, pt, self.tris, w, n, target)
            self.stats["impulses"] += acted
            unresolved = len(pv)
            if acted == 0:
                break
        self.stats["unresolved"] = unresolved
        return base + dt * v, v

    def _pairs(self, x: np.ndarray, radius: float):
        x = np.ascontiguousarray(x, dtype=float)
        h = SpatialHash(*triangle_boxes(x, self.tris, radius))
        return self._kept(*vf_proximity(x, self.tris, h.lo, h.hi, h.cell, h.start, h.items, radius))

    def _kept(self, pv, pt, *rest):
        """The pairs whose vertex and triangle are not ignored."""
        if not self._ignored.any():
            return (pv, pt, *rest)
        keep = ~(self._ignored[pv] | self._ignored[self.tris[pt]].any(axis=1))
        return (pv[keep], pt[keep], *(r[keep] for r in rest))
