"""Continuous collision detection for the crossing guard: the first time at which a moving point
meets a moving triangle, or a moving edge meets a moving edge, from either side, over candidate
lists. Both meshes move linearly over [0, 1]; a static one passes the same positions twice.

Meeting means coplanarity (the cubic of Provot 1997, `geometry.coplanar_times`) with the points
within `tol` of each other at that time. A triangle's surfaces can only start crossing another's
at such an event (a vertex through a face or an edge through an edge), so a motion free of events
keeps an intersection-free pair of meshes free of intersections.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import earliest_contact, may_become_coplanar
from efabric.physics.collision.self_kernels import earliest_edge_contact

NO_EVENT = 2.0  # the time reported for a pair that does not meet during the motion


@njit(cache=True)
def _normal_speed(n, rel):
    """|rel . n| / |n|: the approach speed along an unnormalised normal n."""
    norm = np.sqrt(n @ n)
    return abs(rel @ n) / norm if norm > 0.0 else np.sqrt(rel @ rel)


@njit(cache=True)
def _point_triangle(p0, p1, a0, a1, b0, b1, c0, c1, roots, tol):
    """Earliest t in [0, 1] at which point p(t) lies on triangle a(t) b(t) c(t), else NO_EVENT,
    and the point's speed towards the triangle's plane then (per unit of t)."""
    best, speed = NO_EVENT, 0.0
    for side in range(2):
        # the point entering the plane from the front, then (corners b, c swapped) from the back
        if side == 0:
            t, wa, wb, wc = earliest_contact(p0, p1, a0, a1, b0, b1, c0, c1, best, roots, tol)
        else:
            t, wa, wc, wb = earliest_contact(p0, p1, a0, a1, c0, c1, b0, b1, best, roots, tol)
        if t >= 0.0:
            best = t
            a = a0 + t * (a1 - a0)
            rel = (p1 - p0) - wa * (a1 - a0) - wb * (b1 - b0) - wc * (c1 - c0)
            speed = _normal_speed(np.cross(b0 + t * (b1 - b0) - a, c0 + t * (c1 - c0) - a), rel)
    return best, speed


@njit(cache=True)
def _edge_edge(a0, a1, b0, b1, c0, c1, d0, d1, roots, tol):
    """Earliest t in [0, 1] at which segments a(t) b(t) and c(t) d(t) meet, else NO_EVENT, and
    their speed towards each other across both then (per unit of t)."""
    t, s, u = earliest_edge_contact(a0, a1, b0, b1, c0, c1, d0, d1, NO_EVENT, roots, tol)
    if t < 0.0:
        return NO_EVENT, 0.0
    rel = ((1.0 - s) * (a1 - a0) + s * (b1 - b0)) - ((1.0 - u) * (c1 - c0) + u * (d1 - d0))
    a, c = a0 + t * (a1 - a0), c0 + t * (c1 - c0)
    return t, _normal_speed(np.cross(b0 + t * (b1 - b0) - a, d0 + t * (d1 - d0) - c), rel)


@njit(cache=True)
def point_triangle_times(p0, p1, points, t0, t1, tris, cand_p, cand_t, check, tol):
    """Event times (k,) of candidate pairs (point points[cand_p], triangle tris[cand_t]) and the
    approach speeds then (k,); points move p0 -> p1, triangle corners t0 -> t1. Pairs with
    check[k] False are not tested."""
    out = np.full(cand_p.shape[0], NO_EVENT)
    speed = np.zeros(cand_p.shape[0])
    roots = np.empty(3)
    for k in range(cand_p.shape[0]):
        if not check[k]:
            continue
        i = points[cand_p[k]]
        a, b, c = tris[cand_t[k], 0], tris[cand_t[k], 1], tris[cand_t[k], 2]
        if not may_become_coplanar(p0, p1, i, t0, t1, a, t0, t1, b, t0, t1, c):
            continue
        out[k], speed[k] = _point_triangle(p0[i], p1[i], t0[a], t1[a], t0[b], t1[b], t0[c], t1[c],
                                           roots, tol)
    return out, speed


@njit(cache=True)
def edge_edge_times(x0, x1, edges, y0, y1, other_edges, cand_e, cand_f, check, tol):
    """Event times (k,) and approach speeds (k,) of candidate pairs (edges[cand_e] moving
    x0 -> x1, other_edges[cand_f] moving y0 -> y1). Pairs with check[k] False are not tested."""
    out = np.full(cand_e.shape[0], NO_EVENT)
    speed = np.zeros(cand_e.shape[0])
    roots = np.empty(3)
    for k in range(cand_e.shape[0]):
        if not check[k]:
            continue
        a, b = edges[cand_e[k], 0], edges[cand_e[k], 1]
        c, d = other_edges[cand_f[k], 0], other_edges[cand_f[k], 1]
        if not may_become_coplanar(y0, y1, d, x0, x1, a, x0, x1, b, y0, y1, c):
            continue
        out[k], speed[k] = _edge_edge(x0[a], x1[a], x0[b], x1[b], y0[c], y1[c], y0[d], y1[d], roots, tol)
    return out, speed
