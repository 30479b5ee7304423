"""Numba kernels of cloth-versus-body collision: nearest surface point and swept (CCD) contact."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import (
    closest_by_index,
    earliest_contact,
    may_become_coplanar,
    pseudo_normal,
)
from efabric.physics.collision.spatial_hash import query_box


@njit(cache=True)
def nearest_surface(points, active, V, tris, face_n, edge_n, vert_n, lo, hi, cell, start, items, radius):
    """For each active point: nearest triangle within `radius` (or -1), signed distance,
    barycentric weights and outward unit normal (direction from the surface to the point)."""
    n = points.shape[0]
    tri = np.full(n, -1, dtype=np.int64)
    dist = np.full(n, np.inf)
    bary = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    stamp = np.full(tris.shape[0], -1, dtype=np.int64)
    buf = np.empty(tris.shape[0], dtype=np.int64)
    qlo, qhi = np.empty(3), np.empty(3)  # filled in place: a new array per point costs an allocation
    for i in range(n):
        if not active[i]:
            continue
        p = points[i]
        for d in range(3):
            qlo[d], qhi[d] = p[d] - radius, p[d] + radius
        found = query_box(qlo, qhi, lo, hi, cell, start, items, stamp, i, buf)
        best, best_k, wa, wb, wc = radius, -1, 0.0, 0.0, 0.0
        for j in range(found):
            k = buf[j]
            a, b, c, d = closest_by_index(points, i, V, tris[k, 0], tris[k, 1], tris[k, 2])
            if d < best:
                best, best_k, wa, wb, wc = d, k, a, b, c
        if best_k < 0:
            continue
        # the side and normal once, for the nearest triangle only (vector temporaries cost numba
        # a heap operation each)
        k, d = best_k, best
        q = wa * V[tris[k, 0]] + wb * V[tris[k, 1]] + wc * V[tris[k, 2]]
        pn = pseudo_normal(k, wa, wb, wc, tris, face_n, edge_n, vert_n)
        side = 1.0 if (p - q) @ pn >= 0.0 else -1.0
        tri[i] = k
        dist[i] = side * d
        bary[i, 0], bary[i, 1], bary[i, 2] = wa, wb, wc
        if d > 1e-9:
            normal[i] = side * (p - q) / d
        else:
            normal[i] = pn
    return tri, dist, bary, normal


@njit(cache=True)
def swept_contact(x0, x1, active, V0, V1, tris, lo, hi, cell, start, items, tol):
    """For each active point moving x0 -> x1 against triangles moving V0 -> V1: the earliest
    time t in [0, 1] it enters a triangle from the front (-1 if none), the triangle, its weights."""
    n = x0.shape[0]
    hit_t = np.full(n, -1.0)
    tri = np.full(n, -1, dtype=np.int64)
    bary = np.zeros((n, 3))
    stamp = np.full(tris.shape[0], -1, dtype=np.int64)
    buf = np.empty(tris.shape[0], dtype=np.int64)
    roots = np.empty(3)
    qlo, qhi = np.empty(3), np.empty(3)
    for i in range(n):
        if not active[i]:
            continue
        for d in range(3):
            qlo[d], qhi[d] = min(x0[i, d], x1[i, d]) - tol, max(x0[i, d], x1[i, d]) + tol
        found = query_box(qlo, qhi, lo, hi, cell, start, items, stamp, i, buf)
        best = 2.0
        for j in range(found):
            k = buf[j]
            ia, ib, ic = tris[k, 0], tris[k, 1], tris[k, 2]
            if not may_become_coplanar(x0, x1, i, V0, V1, ia, V0, V1, ib, V0, V1, ic):
                continue
            t, wa, wb, wc = earliest_contact(x0[i], x1[i], V0[ia], V1[ia], V0[ib], V1[ib], V0[ic],
                                             V1[ic], best, roots, tol)
            if t >= 0.0:
                best = t
                tri[i] = k
                bary[i, 0], bary[i, 1], bary[i, 2] = wa, wb, wc
        if best <= 1.0:
            hit_t[i] = best
    return hit_t, tri, bary
