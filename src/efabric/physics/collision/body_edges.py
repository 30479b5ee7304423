"""Cloth edges against body edges: a penalty that keeps a cloth edge off a body ridge that lies
between its two vertices (the third way of two-way contact: the BodyCollider keeps cloth vertices
off body triangles, BodyFaceRepulsion keeps body vertices off cloth triangles)."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.checks import mesh_edges
from efabric.physics.collision.geometry import mesh_normals
from efabric.physics.collision.penalty import FrozenPlanePenalty
from efabric.physics.collision.self_kernels import segment_params
from efabric.physics.collision.spatial_hash import SpatialHash, query_box

DEPTH = 2.5  # thicknesses below a ridge at which a cloth edge is still caught
PARALLEL = 0.05  # sin of the angle below which two edges count as parallel (vertex terms hold them)
RIDGE = np.cos(np.radians(10.0))  # a convex body edge whose faces' normals differ by more is a ridge


@njit(cache=True)
def _nearest_ridges(x, cloth_edges, body, body_edges, ridge_n, lo, hi, cell, start, items, below, side):
    """For each cloth edge: the nearest ridge whose closest points to it are interior to both, the
    cloth's point within `side` of the ridge's normal line and under the ridge, by at most `below`
    along that normal (-1 if none), with the cloth edge's parameter s there. In scalars: a
    temporary vector costs numba a heap operation, and this runs for every candidate pair."""
    m = cloth_edges.shape[0]
    ridge = np.full(m, -1, dtype=np.int64)
    nearest = np.full(m, np.inf)
    param = np.zeros(m)
    stamp = np.full(body_edges.shape[0], -1, dtype=np.int64)
    buf = np.empty(body_edges.shape[0], dtype=np.int64)
    qlo, qhi = np.empty(3), np.empty(3)
    reach = below + side
    for k in range(m):
        i0, i1 = cloth_edges[k, 0], cloth_edges[k, 1]
        for d in range(3):
            qlo[d] = min(x[i0, d], x[i1, d]) - reach
            qhi[d] = max(x[i0, d], x[i1, d]) + reach
        found = query_box(qlo, qhi, lo, hi, cell, start, items, stamp, k, buf)
        px, py, pz = x[i0, 0], x[i0, 1], x[i0, 2]
        dpx, dpy, dpz = x[i1, 0] - px, x[i1, 1] - py, x[i1, 2] - pz
        a = dpx * dpx + dpy * dpy + dpz * dpz
        for j in range(found):
            e = buf[j]
            j0, j1 = body_edges[e, 0], body_edges[e, 1]
            qx, qy, qz = body[j0, 0], body[j0, 1], body[j0, 2]
            dqx, dqy, dqz = body[j1, 0] - qx, body[j1, 1] - qy, body[j1, 2] - qz
            cx, cy, cz = dpy * dqz - dpz * dqy, dpz * dqx - dpx * dqz, dpx * dqy - dpy * dqx
            ee = dqx * dqx + dqy * dqy + dqz * dqz
            if cx * cx + cy * cy + cz * cz <= (PARALLEL * PARALLEL) * a * ee:
                continue
            rx, ry, rz = px - qx, py - qy, pz - qz
            s, u = segment_params(a, dpx * dqx + dpy * dqy + dpz * dqz, dpx * rx + dpy * ry + dpz * rz,
                                   ee, dqx * rx + dqy * ry + dqz * rz)
            if s <= 0.0 or s >= 1.0 or u <= 0.0 or u >= 1.0:
                continue  # an end is nearest: the vertex-triangle terms hold it
            ox, oy, oz = rx + s * dpx - u * dqx, ry + s * dpy - u * dqy, rz + s * dpz - u * dqz
            nx, ny, nz = ridge_n[e, 0], ridge_n[e, 1], ridge_n[e, 2]
            g = ox * nx + oy * ny + oz * nz
            lx, ly, lz = ox - g * nx, oy - g * ny, oz - g * nz
            if lx * lx + ly * ly + lz * lz > side * side or not -below <= g < 0.0:
                continue
            distance = ox * ox + oy * oy + oz * oz
            if distance < nearest[k]:
                nearest[k] = distance
                ridge[k] = e
                param[k] = s
    return ridge, param


class BodyEdgeRepulsion(FrozenPlanePenalty):
    """A cloth edge that a body ridge (a convex edge, `_ridges`) cuts, its closest point to the
    ridge up to DEPTH thicknesses under it, is pushed out along the ridge's normal n (the mean of
    its faces'), f = k (h - g) w_i n on the edge's two vertices (weights 1 - s, s) while its height
    g over the ridge is under the thickness h (FrozenPlanePenalty). The body is still.

    Only edges already cut are caught: tracking every edge near a ridge as well (up to 2 thicknesses
    above) held cloth off the ridges but left more crossings elsewhere (demo skirt 0 -> 8 / 22 / 2)."""

    def __init__(self, body_vertices: np.ndarray, body_faces: np.ndarray, triangles: np.ndarray,
                 mass: np.ndarray, thickness: float = 4e-3, stiffness: float | None = None):
        super().__init__(self.cloth_elements(triangles), mass, thickness, stiffness)
        self.body = np.ascontiguousarray(body_vertices, dtype=float)
        faces = np.asarray(body_faces, dtype=np.int64)
        edges = mesh_edges(faces)
        normals, ridge = _ridges(self.body, faces, edges)
        self.body_edges = np.ascontiguousarray(edges[ridge])
        self.ridge_normals = np.ascontiguousarray(normals[ridge])
        ends = self.body[self.body_edges]
        self._hash = SpatialHash(ends.min(axis=1), ends.max(axis=1), cell=max(10.0 * self.thickness, 1e-3))

    cloth_elements = staticmethod(mesh_edges)

    @property
    def edges(self) -> np.ndarray:
        """The cloth's edges (e, 2)."""
        return self.elements

    def _find(self, x: np.ndarray):
        h = self._hash
        ridge, s = _nearest_ridges(np.ascontiguousarray(x, dtype=float), self.elements, self.body,
                                   self.body_edges, self.ridge_normals, h.lo, h.hi, h.cell, h.start,
                                   h.items, DEPTH * self.thickness, self.thickness)
        hit = np.flatnonzero(ridge >= 0)
        e = ridge[hit]
        n = self.ridge_normals[e]
        # the ridge's offset along n: n is normal to the edge (its faces' normals are), so any of its
        # points gives it, and the height stays right as the closest point slides along the ridge
        base = np.einsum("ij,ij->i", self.body[self.body_edges[e, 0]], n)
        return hit, np.column_stack([1.0 - s[hit], s[hit]]), n, base


def _ridges(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (e, 3) of a closed mesh's unique edges (`mesh_edges` order), the mean of their
    two faces', and which edges are ridges: convex (each face's far corner below the other face)
    with face normals more than 10 degrees apart."""
    face = mesh_normals(vertices, faces)[0]
    half = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    far = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])  # the corner opposite each half-edge
    n = int(vertices.shape[0])
    slot = np.searchsorted(edges[:, 0] * n + edges[:, 1], half[:, 0] * n + half[:, 1])
    order = np.argsort(slot, kind="stable")
    counts = np.bincount(slot, minlength=len(edges))
    two = counts == 2
    first = np.full(len(edges), -1)
    second = np.full(len(edges), -1)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    first[two] = order[starts[two]]
    second[two] = order[starts[two] + 1]
    m = len(faces)
    f1, f2 = face[first % m], face[second % m]
    summed = f1 + f2
    normals = summed / np.maximum(np.linalg.norm(summed, axis=1, keepdims=True), 1e-300)
    q = vertices[edges[:, 0]]
    convex = np.einsum("ij,ij->i", vertices[far[second]] - q, f1) < 0.0
    sharp = np.einsum("ij,ij->i", f1, f2) < RIDGE
    return normals, two & convex & sharp
