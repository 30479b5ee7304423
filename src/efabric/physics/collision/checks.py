"""Checks of a final state: cloth points inside the body, and intersecting cloth triangle pairs."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import segment_hits_triangle
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes


@njit(cache=True)
def winding_numbers(points, V, tris):
    """Generalised winding number of a closed mesh at each point (1 inside, 0 outside).

    Sum of signed solid angles, Van Oosterom & Strackee (1983), divided by 4 pi.
    """
    out = np.zeros(points.shape[0])
    for i in range(points.shape[0]):
        total = 0.0
        for k in range(tris.shape[0]):
            a = V[tris[k, 0]] - points[i]
            b = V[tris[k, 1]] - points[i]
            c = V[tris[k, 2]] - points[i]
            la, lb, lc = np.sqrt(a @ a), np.sqrt(b @ b), np.sqrt(c @ c)
            num = a @ np.cross(b, c)
            den = la * lb * lc + (a @ b) * lc + (b @ c) * la + (c @ a) * lb
            total += 2.0 * np.arctan2(num, den)
        out[i] = total / (4.0 * np.pi)
    return out


def count_inside(points: np.ndarray, body_vertices: np.ndarray, body_faces: np.ndarray) -> int:
    """How many points lie inside the closed body (winding number above 1/2)."""
    p = np.ascontiguousarray(points, dtype=float)
    lo, hi = body_vertices.min(axis=0), body_vertices.max(axis=0)
    box = np.all((p >= lo) & (p <= hi), axis=1)
    if not box.any():
        return 0
    w = winding_numbers(p[box], np.ascontiguousarray(body_vertices, dtype=float),
                        np.ascontiguousarray(body_faces, dtype=np.int64))
    return int(np.sum(w > 0.5))


@njit(cache=True)
def _intersecting(first, second, x, tris):
    hits = 0
    for p in range(first.shape[0]):
        i, j = first[p], second[p]
        if i >= j:
            continue
        ti, tj = tris[i], tris[j]
        shared = False
        for a in range(3):
            for b in range(3):
                if ti[a] == tj[b]:
                    shared = True
        if shared:
            continue
        crossed = False
        for s, t in ((ti, tj), (tj, ti)):
            for e in range(3):
                if segment_hits_triangle(x[s[e]], x[s[(e + 1) % 3]], x[t[0]], x[t[1]], x[t[2]]):
                    crossed = True
        if crossed:
            hits += 1
    return hits


def count_intersecting_triangle_pairs(x: np.ndarray, triangles: np.ndarray) -> int:
    """Pairs of triangles sharing no vertex whose surfaces cross (an edge of one pierces the other)."""
    x = np.ascontiguousarray(x, dtype=float)
    tris = np.ascontiguousarray(triangles, dtype=np.int64)
    lo, hi = triangle_boxes(x, tris)
    first, second = SpatialHash(lo, hi).pairs(lo, hi)
    return int(_intersecting(first, second, x, tris))
