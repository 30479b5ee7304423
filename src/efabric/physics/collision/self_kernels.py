"""Numba kernels of cloth self-collision: vertex-triangle proximity, two-sided CCD, impulses."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import (
    closest_on_triangle,
    coplanar_times,
    distance_to_weighted,
    earliest_contact,
)
from efabric.physics.collision.spatial_hash import query_box


@njit(cache=True)
def vf_proximity(x, tris, lo, hi, cell, start, items, radius):
    """Vertex-triangle pairs closer than `radius`, the vertex above or below the triangle (not a
    corner of it, not beside it within the same surface):
    vertex, triangle, weights (k, 3), distance, unit direction from the triangle to the vertex."""
    pv, pt, pw, pd, pn = _lists()
    stamp = np.full(tris.shape[0], -1, dtype=np.int64)
    buf = np.empty(tris.shape[0], dtype=np.int64)
    for i in range(x.shape[0]):
        p = x[i]
        found = query_box(p - radius, p + radius, lo, hi, cell, start, items, stamp, i, buf)
        for j in range(found):
            k = buf[j]
            if tris[k, 0] == i or tris[k, 1] == i or tris[k, 2] == i:
                continue
            a, b, c = x[tris[k, 0]], x[tris[k, 1]], x[tris[k, 2]]
            wa, wb, wc = closest_on_triangle(p, a, b, c)
            d = distance_to_weighted(p, a, b, c, wa, wb, wc)
            if d >= radius:
                continue
            q = wa * a + wb * b + wc * c
            fn = np.cross(b - a, c - a)
            fn = fn / np.sqrt((fn * fn).sum())
            n = (p - q) / d if d > 1e-12 else fn
            side = n @ fn
            if abs(side) < 0.5:
                continue  # beside the triangle in its own surface (a neighbour), not a layer above it
            # push along the face normal: the direction to a closest vertex or edge tilts with any
            # sideways offset, and a layer lying on another would be driven further sideways
            n = fn if side > 0 else -fn
            pv.append(i)
            pt.append(k)
            pw.append(np.array([wa, wb, wc]))
            pd.append(d)
            pn.append(n)
    return _pack(pv, pt, pw, pd, pn)


@njit(cache=True)
def _lists():
    """Empty typed lists for pair results (numba must see an element type)."""
    pv, pt, pw, pd, pn = [0], [0], [np.zeros(3)], [0.0], [np.zeros(3)]
    pv.pop()
    pt.pop()
    pw.pop()
    pd.pop()
    pn.pop()
    return pv, pt, pw, pd, pn


@njit(cache=True)
def _pack(pv, pt, pw, pd, pn):
    m = len(pv)
    w = np.empty((m, 3))
    n = np.empty((m, 3))
    for i in range(m):
        w[i] = pw[i]
        n[i] = pn[i]
    return (np.array(pv, dtype=np.int64), np.array(pt, dtype=np.int64), w,
            np.array(pd, dtype=np.float64), n)


@njit(cache=True)
def vf_ccd(x0, x1, tris, lo, hi, cell, start, items, tol):
    """Earliest crossing of each vertex through a cloth triangle (either side) over x0 -> x1:
    vertex, triangle, weights at contact, time, unit normal towards the vertex's starting side."""
    pv, pt, pw, pd, pn = _lists()
    stamp = np.full(tris.shape[0], -1, dtype=np.int64)
    buf = np.empty(tris.shape[0], dtype=np.int64)
    roots = np.empty(3)
    for i in range(x0.shape[0]):
        qlo = np.minimum(x0[i], x1[i]) - tol
        qhi = np.maximum(x0[i], x1[i]) + tol
        found = query_box(qlo, qhi, lo, hi, cell, start, items, stamp, i, buf)
        best, best_k, best_w, best_n = 2.0, -1, np.zeros(3), np.zeros(3)
        for j in range(found):
            k = buf[j]
            ia, ib, ic = tris[k, 0], tris[k, 1], tris[k, 2]
            if ia == i or ib == i or ic == i:
                continue
            for flip in range(2):
                jb, jc = (ib, ic) if flip == 0 else (ic, ib)
                t, wa, wb, wc = earliest_contact(x0[i], x1[i], x0[ia], x1[ia], x0[jb], x1[jb], x0[jc],
                                                 x1[jc], best, roots, tol)
                if t >= 0.0:
                    a = x0[ia] + t * (x1[ia] - x0[ia])
                    nn = np.cross(x0[jb] + t * (x1[jb] - x0[jb]) - a, x0[jc] + t * (x1[jc] - x0[jc]) - a)
                    best, best_k = t, k
                    best_n = nn / np.sqrt((nn * nn).sum())
                    best_w = np.array([wa, wb, wc]) if flip == 0 else np.array([wa, wc, wb])
        if best_k >= 0:
            pv.append(i)
            pt.append(best_k)
            pw.append(best_w)
            pd.append(best)
            pn.append(best_n)
    return _pack(pv, pt, pw, pd, pn)


@njit(cache=True)
def apply_impulses(v, inv_mass, idx, coef, n, target):
    """Inelastic impulses on contacts, one after another (Bridson et al. 2002). Contact k is the
    relative velocity sum_j coef[k, j] v[idx[k, j]] of four points (vertex-triangle or
    edge-edge); its normal component is raised to at least target[k]. Returns how many acted."""
    acted = 0
    for k in range(idx.shape[0]):
        vn = 0.0
        denom = 0.0
        for j in range(4):
            vn += coef[k, j] * (v[idx[k, j]] @ n[k])
            denom += coef[k, j] ** 2 * inv_mass[idx[k, j]]
        if vn >= target[k] or denom <= 0.0:
            continue
        impulse = (target[k] - vn) / denom
        for j in range(4):
            v[idx[k, j]] += impulse * coef[k, j] * inv_mass[idx[k, j]] * n[k]
        acted += 1
    return acted


@njit(cache=True)
def segment_closest(p0, p1, q0, q1):
    """Parameters (s, u) in [0, 1] of the closest points of segments p0p1 and q0q1 (Ericson 5.1.9)."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = d1 @ d1
    e = d2 @ d2
    f = d2 @ r
    if a <= 1e-300 and e <= 1e-300:
        return 0.0, 0.0
    if a <= 1e-300:
        return 0.0, min(max(f / e, 0.0), 1.0)
    c = d1 @ r
    if e <= 1e-300:
        return min(max(-c / a, 0.0), 1.0), 0.0
    b = d1 @ d2
    den = a * e - b * b
    s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > 1e-300 else 0.0
    u = (b * s + f) / e
    if u < 0.0:
        u = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif u > 1.0:
        u = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    return s, u


@njit(cache=True)
def _edge_pair_lists():
    """Empty typed lists for edge pairs and their parameters (numba must see an element type)."""
    first, second, ss, uu = [0], [0], [0.0], [0.0]
    first.pop()
    second.pop()
    ss.pop()
    uu.pop()
    return first, second, ss, uu


@njit(cache=True)
def edge_candidates(edges, lo, hi, cell, start, items, grow):
    """Pairs (e1 < e2) of edges sharing no vertex whose boxes (hashed lo, hi) come within `grow`."""
    first, second, _, _ = _edge_pair_lists()
    stamp = np.full(edges.shape[0], -1, dtype=np.int64)
    buf = np.empty(edges.shape[0], dtype=np.int64)
    for e in range(edges.shape[0]):
        ia, ib = edges[e, 0], edges[e, 1]
        found = query_box(lo[e] - grow, hi[e] + grow, lo, hi, cell, start, items, stamp, e, buf)
        for j in range(found):
            g = buf[j]
            ic, id_ = edges[g, 0], edges[g, 1]
            if g > e and ic != ia and ic != ib and id_ != ia and id_ != ib:
                first.append(e)
                second.append(g)
    return np.array(first, dtype=np.int64), np.array(second, dtype=np.int64)


@njit(cache=True)
def ee_ccd(x0, x1, edges, e1, e2, tol):
    """For candidate edge pairs (e1, e2), the earliest time over x0 -> x1 at which the four points
    are coplanar with the segments within tol. Returns the pairs that meet: (e1, e2, s, u, t)."""
    first, second, ss, uu = _edge_pair_lists()
    tt = [0.0]
    tt.pop()
    roots = np.empty(3)
    for k in range(e1.shape[0]):
        ia, ib = edges[e1[k], 0], edges[e1[k], 1]
        ic, id_ = edges[e2[k], 0], edges[e2[k], 1]
        best, bs, bu = 2.0, 0.0, 0.0
        for flip in range(2):
            jb, jc = (ib, ic) if flip == 0 else (ic, ib)
            m = coplanar_times(x0[id_], x1[id_], x0[ia], x1[ia], x0[jb], x1[jb], x0[jc], x1[jc], roots)
            for r in range(m):
                t = roots[r]
                if t >= best:
                    break
                a = x0[ia] + t * (x1[ia] - x0[ia])
                b = x0[ib] + t * (x1[ib] - x0[ib])
                c = x0[ic] + t * (x1[ic] - x0[ic])
                d = x0[id_] + t * (x1[id_] - x0[id_])
                s, u = segment_closest(a, b, c, d)
                gap = (a + s * (b - a)) - (c + u * (d - c))
                if gap @ gap <= tol * tol:
                    best, bs, bu = t, s, u
                    break
        if best <= 1.0:
            first.append(e1[k])
            second.append(e2[k])
            ss.append(bs)
            uu.append(bu)
            tt.append(best)
    return (np.array(first, dtype=np.int64), np.array(second, dtype=np.int64), np.array(ss),
            np.array(uu), np.array(tt))


@njit(cache=True)
def ee_proximity(x, edges, edge_normal, e1, e2, radius):
    """Candidate edge pairs closer than `radius` at interior points of both, not side by side
    within one surface (|n . edge_normal| >= 0.5 for the first edge's face normal):
    (e1, e2, s, u, unit n from the second edge's point to the first's)."""
    first, second, ss, uu = _edge_pair_lists()
    nn = [np.zeros(3)]
    nn.pop()
    for k in range(e1.shape[0]):
        ia, ib = edges[e1[k], 0], edges[e1[k], 1]
        ic, id_ = edges[e2[k], 0], edges[e2[k], 1]
        s, u = segment_closest(x[ia], x[ib], x[ic], x[id_])
        if not (1e-6 < s < 1.0 - 1e-6 and 1e-6 < u < 1.0 - 1e-6):
            continue  # closest at an end point: a vertex-triangle contact covers it
        gap = (x[ia] + s * (x[ib] - x[ia])) - (x[ic] + u * (x[id_] - x[ic]))
        d = np.sqrt(gap @ gap)
        if d >= radius or d <= 1e-12:
            continue
        n = gap / d
        if abs(n @ edge_normal[e1[k]]) < 0.5:
            continue
        first.append(e1[k])
        second.append(e2[k])
        ss.append(s)
        uu.append(u)
        nn.append(n)
    out_n = np.empty((len(first), 3))
    for k in range(len(first)):
        out_n[k] = nn[k]
    return (np.array(first, dtype=np.int64), np.array(second, dtype=np.int64), np.array(ss),
            np.array(uu), out_n)
