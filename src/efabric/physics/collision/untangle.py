"""Untangling of cloth that already intersects itself: descent on the length of the intersection
contour (the idea of Volino & Magnenat-Thalmann 2006, "Resolving surface collisions through
intersection contour minimization"), where collision response, which only prevents crossings,
cannot help."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.checks import intersecting_triangle_pairs


@njit(cache=True)
def _edge_plane_point(p, q, a, b, c):
    """Where the line pq meets the plane of abc (p + s (q - p), s = n.(a - p) / n.(q - p))."""
    n = np.cross(b - a, c - a)
    return p + (n @ (a - p)) / (n @ (q - p)) * (q - p)


@njit(cache=True)
def _pierces(p, q, a, b, c) -> bool:
    """Does segment pq cross the plane of abc strictly inside the closed triangle?"""
    n = np.cross(b - a, c - a)
    sp, sq = n @ (p - a), n @ (q - a)
    if sp * sq > 0.0 or sp == sq:
        return False
    x = _edge_plane_point(p, q, a, b, c)
    return (n @ np.cross(b - x, c - x) >= 0.0 and n @ np.cross(c - x, a - x) >= 0.0
            and n @ np.cross(a - x, b - x) >= 0.0)


@njit(cache=True)
def _end_gradient(x, e, direction, sign, grad):
    """Add sign * direction . d P / d x over the five vertices of end e (edge e[0] e[1] through the
    plane of e[2] e[3] e[4]), by central differences."""
    eps = 1e-7 * np.sqrt(np.sum((x[e[1]] - x[e[0]]) ** 2))
    for v in range(5):
        for c in range(3):
            y = x[e[v], c]
            x[e[v], c] = y + eps
            hi = _edge_plane_point(x[e[0]], x[e[1]], x[e[2]], x[e[3]], x[e[4]])
            x[e[v], c] = y - eps
            lo = _edge_plane_point(x[e[0]], x[e[1]], x[e[2]], x[e[3]], x[e[4]])
            x[e[v], c] = y
            grad[e[v], c] += sign * (direction @ (hi - lo)) / (2.0 * eps)


@njit(cache=True)
def _contour_gradient(x, tris, pairs):
    """d L / d x (n, 3) of the total length L of the intersection segments of the crossing
    triangle pairs; each segment end is an edge of one triangle piercing the other (or, for
    triangles sharing a vertex, that vertex), and its derivative by the vertices involved is
    taken by central differences."""
    grad = np.zeros_like(x)
    ends = np.empty((6, 5), dtype=np.int64)
    for k in range(pairs.shape[0]):
        t0, t1 = tris[pairs[k, 0]], tris[pairs[k, 1]]
        common = -1
        for a in range(3):
            for b in range(3):
                if t0[a] == t1[b]:
                    common = t0[a]
        m = 0
        for s, t in ((t0, t1), (t1, t0)):
            for e in range(3):
                i, j = s[e], s[(e + 1) % 3]
                if i == common or j == common:
                    continue  # an edge from the shared vertex meets the other triangle there
                if _pierces(x[i], x[j], x[t[0]], x[t[1]], x[t[2]]):
                    ends[m, 0], ends[m, 1], ends[m, 2], ends[m, 3], ends[m, 4] = i, j, t[0], t[1], t[2]
                    m += 1
        if m < (1 if common >= 0 else 2):
            continue  # touching, not crossing
        points = np.empty((m, 3))
        for r in range(m):
            e = ends[r]
            points[r] = _edge_plane_point(x[e[0]], x[e[1]], x[e[2]], x[e[3]], x[e[4]])
        if common >= 0:
            # the segment runs from the shared vertex to where the far edge pierces
            best, r1 = -1.0, 0
            for r in range(m):
                d = np.sum((points[r] - x[common]) ** 2)
                if d > best:
                    best, r1 = d, r
            length = np.sqrt(best)
            if length == 0.0:
                continue
            direction = (points[r1] - x[common]) / length
            grad[common] -= direction
            _end_gradient(x, ends[r1], direction, 1.0, grad)
            continue
        # a segment through a vertex lists an end twice: keep the two farthest apart
        best, r0, r1 = -1.0, 0, 1
        for r in range(m):
            for u in range(r + 1, m):
                d = np.sum((points[r] - points[u]) ** 2)
                if d > best:
                    best, r0, r1 = d, r, u
        length = np.sqrt(best)
        if length == 0.0:
            continue
        direction = (points[r1] - points[r0]) / length
        _end_gradient(x, ends[r0], direction, -1.0, grad)
        _end_gradient(x, ends[r1], direction, 1.0, grad)
    return grad


def untangle(
    x: np.ndarray, triangles: np.ndarray, movable: np.ndarray, step: float = 1e-3, iterations: int = 50,
) -> np.ndarray:
    """Displacement (n, 3), m, that removes crossings of the triangles: up to `iterations` steps down
    the gradient of the intersection contour's length, the movable vertex with the largest
    gradient moving `step` m each time; zero where no triangle crosses (neighbours sharing a vertex
    included)."""
    x0 = np.ascontiguousarray(x, dtype=float)
    tris = np.ascontiguousarray(triangles, dtype=np.int64)
    still = ~np.asarray(movable, dtype=bool)
    y = x0.copy()
    for _ in range(iterations):
        pairs = intersecting_triangle_pairs(y, tris, neighbours=True)
        if not len(pairs):
            break
        grad = _contour_gradient(y, tris, np.ascontiguousarray(pairs, dtype=np.int64))
        grad[still] = 0.0
        largest = float(np.sqrt((grad**2).sum(axis=1)).max())
        if largest == 0.0:
            break
        y -= (step / largest) * grad
    return y - x0
