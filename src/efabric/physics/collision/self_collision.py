"""Cloth against itself: vertex-triangle repulsion (a penalty ForceTerm with its Jacobian) and
CCD-based inelastic impulses after each step (Bridson, Fedkiw & Anderson 2002)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from efabric.physics.collision.candidates import SelfBroadPhase, SweptCandidates
from efabric.physics.collision.self_kernels import (
    apply_impulses,
    ee_ccd,
    ee_proximity,
    vf_ccd,
    vf_proximity,
)
from efabric.physics.constraints import VertexConstraints
from efabric.physics.forces.base import ForceResult
from efabric.physics.model import ClothModel

MAX_PASSES = 8  # CCD-impulse rounds per step before giving up (remaining crossings are counted)
SLACK = 0.5  # thicknesses of room around a broad phase's motions, so that the next queries reuse it
CCD_TOL = 1e-7  # m: a CCD contact is a point within this distance of the triangle or the other edge


class SelfCollider:
    """Keeps cloth layers `thickness` m apart. As a ForceTerm: repulsion k (h - d) along the
    pair's separation for vertex-triangle pairs closer than h. As a CollisionHandler: end_step
    finds vertices crossing triangles and edges crossing edges during the step (CCD) and stops
    them with inelastic impulses.

    stiffness (N/m) defaults to 1000 times the weight of a mean vertex per thickness.
    """

    def __init__(self, model: ClothModel, thickness: float = 4e-3, stiffness: float | None = None):
        self.tris = np.ascontiguousarray(model.triangles, dtype=np.int64)
        self.edges = np.ascontiguousarray(model.edges, dtype=np.int64)
        self.edge_tri = np.ascontiguousarray(model.edge_triangles[:, 0], dtype=np.int64)
        self.n = model.n_vertices
        self.thickness = float(thickness)
        mean_mass = float(np.mean(model.mass))
        self.stiffness = 1000.0 * mean_mass * 9.81 / thickness if stiffness is None else float(stiffness)
        inv = np.where(model.mass > 0, 1.0 / np.maximum(model.mass, 1e-300), 0.0)
        self.inv_mass = np.where(model.fixed, 0.0, inv)
        self.stats = {"impulses": 0, "unresolved": 0, "pairs": 0, "broad_phases": 0}
        self._frozen = None
        self._broad = SelfBroadPhase(self.n, self.tris, self.edges, self.edge_tri)
        self._candidates: SweptCandidates | None = None
        self.ignored = np.zeros(self.n, dtype=bool)

    def ignore(self, vertices: np.ndarray) -> None:
        """Leave out pairs of `vertices` and of triangles touching them (open seams, whose partners
        must be allowed to meet)."""
        self.ignored[:] = False
        self.ignored[np.asarray(vertices, dtype=np.int64)] = True

    # -- ForceTerm -----------------------------------------------------------------------------
    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        """Penalty force f = k (h - d) n on each contact's points, scaled by their weights: on a
        vertex and, times -w_i, on the triangle's corners; on two edges' end points likewise.

        The pairs, their weights and normals are those found by begin_step (or at x when none
        were), so the force is a smooth function of x within a step, as Newton needs."""
        if self._frozen is None:
            self._frozen = self._contacts(x, self.thickness)
        idx, coef, n = self._frozen  # (k, 4), (k, 4), (k, 3)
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
        self._frozen = self._contacts(x, 2.0 * self.thickness)
        self.stats["pairs"] = len(self._frozen[0])
        self.stats["edge_pairs"] = int(np.sum(self._frozen[1][:, 0] < 1.0))  # vertex weights are 1

    def resolve_motion(self, x_start: np.ndarray, x_end: np.ndarray) -> np.ndarray:
        """Positions of the motion x_start -> x_end (a merge, a placement) checked as one step of
        unit length, so that it pushes cloth aside instead of through it."""
        return self.end_step(x_start, x_end, x_end - x_start, 1.0)[0]

    def end_step(self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Impulses on approaching close pairs, then CCD rounds until no vertex crosses a triangle.

        Positions move by dt times the velocity change, so earlier corrections (the body's push-out)
        are kept."""
        x0 = np.ascontiguousarray(x_start, dtype=float)
        v = np.array(v_end, dtype=float)
        x1 = np.array(x_end, dtype=float)
        base = x1 - dt * v  # x_end = base + dt * v, whatever corrections made x_end
        self.candidates(x0, x1, 0.5 * self.thickness)  # one broad phase for the proximity and the CCD
        idx, coef, n = self._contacts(x1, self.thickness)
        # close pairs: inelastic, the approaching relative normal velocity is removed
        self.stats["impulses"] += apply_impulses(v, self.inv_mass, idx, coef, n, np.zeros(len(idx)))
        unresolved = 0
        for _ in range(MAX_PASSES):
            x1 = base + dt * v
            idx, coef, n = self._crossings(x0, x1)
            unresolved = len(idx)
            if unresolved == 0:
                break
            # orient each normal from the second group to the first at the start, and ask for a
            # relative normal speed that leaves 10 % of the thickness at the end of the step
            sep = np.einsum("kj,kji->ki", coef, x0[idx])
            side = np.where(np.einsum("ki,ki->k", sep, n) < 0.0, -1.0, 1.0)
            n = n * side[:, None]
            gap = np.einsum("ki,ki->k", sep, n)
            # x_end = base + dt v, and base differs from x_start where another handler moved points
            rel = np.einsum("kj,kji->ki", coef, (base - x0)[idx])
            target = (-(gap - 0.1 * self.thickness) - np.einsum("ki,ki->k", rel, n)) / dt
            acted = apply_impulses(v, self.inv_mass, idx, coef, n, target)
            self.stats["impulses"] += acted
            if acted == 0:
                break
        self.stats["unresolved"] = unresolved
        return base + dt * v, v

    def _vf_contacts(self, pv: np.ndarray, pt: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Four-point form of vertex-triangle pairs: the vertex minus the triangle point."""
        return np.column_stack([pv, self.tris[pt]]), np.column_stack([np.ones(len(pv)), -w])

    def candidates(self, xa: np.ndarray, xb: np.ndarray, reach: float) -> SweptCandidates:
        """Candidate pairs for contacts within 2 reach along the motions xa -> xb: the last broad
        phase's while its boxes cover these motions, else a new one with SLACK room around them."""
        c = self._candidates
        if c is None or not c.covers(xa, xb, reach):
            c = self._candidates = self._broad.sweep(xa, xb, reach + SLACK * self.thickness)
            self.stats["broad_phases"] += 1
        return c

    def _crossings(self, x0: np.ndarray, x1: np.ndarray):
        """Vertex-triangle and edge-edge contacts during x0 -> x1 (four-point form and normals)."""
        c = self.candidates(x0, x1, CCD_TOL)
        pv, pt, w, _, n_vf = vf_ccd(x0, x1, self.tris, c.vt_vertex, c.vt_triangle, CCD_TOL)
        idx_vf, coef_vf = self._vf_contacts(pv, pt, w)
        e = self.edges
        e1, e2, s, u, t = ee_ccd(x0, x1, e, c.ee_first, c.ee_second, CCD_TOL)
        idx_ee = np.column_stack([e[e1], e[e2]])
        coef_ee = np.column_stack([1.0 - s, s, -(1.0 - u), -u])
        # the normal at contact: across both edges
        xt = x0[idx_ee] + t[:, None, None] * (x1[idx_ee] - x0[idx_ee])
        n_ee = np.cross(xt[:, 1] - xt[:, 0], xt[:, 3] - xt[:, 2])
        n_ee /= np.maximum(np.linalg.norm(n_ee, axis=1, keepdims=True), 1e-300)
        return self._kept(np.concatenate([idx_vf, idx_ee]).astype(np.int64),
                          np.concatenate([coef_vf, coef_ee]), np.concatenate([n_vf, n_ee]))

    def _contacts(self, x: np.ndarray, radius: float):
        """Vertex-triangle and edge-edge pairs closer than `radius`, in four-point form."""
        x = np.ascontiguousarray(x, dtype=float)
        c = self.candidates(x, x, 0.5 * radius)
        pv, pt, w, _, n_vf = vf_proximity(x, self.tris, c.vt_vertex, c.vt_triangle, radius)
        idx_vf, coef_vf = self._vf_contacts(pv, pt, w)
        e = self.edges
        e1, e2, s, u, n_ee = ee_proximity(x, e, self.tris, self.edge_tri, c.ee_first, c.ee_second, radius)
        idx = np.concatenate([idx_vf, np.column_stack([e[e1], e[e2]])]).astype(np.int64)
        coef = np.concatenate([coef_vf, np.column_stack([1.0 - s, s, -(1.0 - u), -u])])
        return self._kept(idx, coef, np.concatenate([n_vf, n_ee]))

    def _kept(self, idx, *rest):
        """The contacts touching no ignored vertex."""
        if not self.ignored.any():
            return (idx, *rest)
        keep = ~self.ignored[idx].any(axis=1)
        return (idx[keep], *(r[keep] for r in rest))
