"""Body vertices against cloth triangles: a penalty that keeps coarse cloth triangles off the
body's vertices (two-way contact; the BodyCollider keeps cloth vertices off body triangles)."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import mesh_normals
from efabric.physics.collision.penalty import FrozenPlanePenalty
from efabric.physics.collision.spatial_hash import SpatialHash, query_box

SEARCH = 2.0  # thicknesses above a body vertex within which its cloth triangle is tracked
DEPTH = 2.5  # thicknesses below a cloth triangle at which a body vertex is still caught


@njit(cache=True)
def _lowest_hits(bv, bn, x, tris, lo, hi, cell, start, items, above, below):
    """For each body vertex b: the cloth triangle its ray b + s n_b meets at the lowest s in
    [-below, above) (-1 if none), that s and the meeting point's weights. Each cloth triangle
    queries the body vertices' hash (lo, hi: the vertices' points) over its box grown by the reach.
    The ray test (Moller-Trumbore) is in scalars: a temporary vector costs numba a heap operation,
    and this runs for every candidate pair."""
    nb, m = bv.shape[0], tris.shape[0]
    tri = np.full(nb, -1, dtype=np.int64)
    gap = np.full(nb, above)
    w = np.zeros((nb, 3))
    stamp = np.full(nb, -1, dtype=np.int64)
    buf = np.empty(nb, dtype=np.int64)
    qlo, qhi = np.empty(3), np.empty(3)
    reach = max(above, below)
    for k in range(m):
        ia, ib, ic = tris[k, 0], tris[k, 1], tris[k, 2]
        for d in range(3):
            qlo[d] = min(x[ia, d], x[ib, d], x[ic, d]) - reach
            qhi[d] = max(x[ia, d], x[ib, d], x[ic, d]) + reach
        found = query_box(qlo, qhi, lo, hi, cell, start, items, stamp, k, buf)
        ax, ay, az = x[ia, 0], x[ia, 1], x[ia, 2]
        e1x, e1y, e1z = x[ib, 0] - ax, x[ib, 1] - ay, x[ib, 2] - az
        e2x, e2y, e2z = x[ic, 0] - ax, x[ic, 1] - ay, x[ic, 2] - az
        scale = 1e-12 * np.sqrt((e1x * e1x + e1y * e1y + e1z * e1z) * (e2x * e2x + e2y * e2y + e2z * e2z))
        for j in range(found):
            i = buf[j]
            nx, ny, nz = bn[i, 0], bn[i, 1], bn[i, 2]
            hx, hy, hz = ny * e2z - nz * e2y, nz * e2x - nx * e2z, nx * e2y - ny * e2x
            det = e1x * hx + e1y * hy + e1z * hz
            if abs(det) <= scale:
                continue
            inv = 1.0 / det
            sx, sy, sz = bv[i, 0] - ax, bv[i, 1] - ay, bv[i, 2] - az
            u = (sx * hx + sy * hy + sz * hz) * inv
            if u < 0.0 or u > 1.0:
                continue
            qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
            v = (nx * qx + ny * qy + nz * qz) * inv
            if v < 0.0 or u + v > 1.0:
                continue
            s = (e2x * qx + e2y * qy + e2z * qz) * inv
            if -below <= s < gap[i]:
                gap[i] = s
                tri[i] = k
                w[i, 0], w[i, 1], w[i, 2] = 1.0 - u - v, u, v
    return tri, gap, w


class BodyFaceRepulsion(FrozenPlanePenalty):
    """For each body vertex b under a cloth triangle (its outward ray meets the triangle at height
    s < SEARCH thicknesses), the triangle's point above b is pushed out along b's normal,
    f = k (h - s) w_i n on the triangle's corners while s < h (FrozenPlanePenalty). The body is
    still (its vertices are hashed once)."""

    def __init__(self, body_vertices: np.ndarray, body_faces: np.ndarray, triangles: np.ndarray,
                 mass: np.ndarray, thickness: float = 4e-3, stiffness: float | None = None):
        super().__init__(triangles, mass, thickness, stiffness)
        self.body = np.ascontiguousarray(body_vertices, dtype=float)
        self.normals = np.ascontiguousarray(mesh_normals(self.body, np.asarray(body_faces, np.int64))[2])
        self._hash = SpatialHash(self.body, self.body, cell=max(10.0 * self.thickness, 1e-3))

    def _find(self, x: np.ndarray):
        h = self._hash
        tri, gap, w = _lowest_hits(self.body, self.normals, np.ascontiguousarray(x, dtype=float),
                                   self.elements, h.lo, h.hi, h.cell, h.start, h.items,
                                   SEARCH * self.thickness, DEPTH * self.thickness)
        hit = np.flatnonzero(tri >= 0)
        n = self.normals[hit]
        return tri[hit], w[hit], n, np.einsum("ij,ij->i", self.body[hit], n)
