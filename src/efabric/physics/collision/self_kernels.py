"""Numba kernels of cloth self-collision over candidate pairs (`candidates.SweptCandidates`):
vertex-triangle and edge-edge proximity, two-sided CCD, impulses."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import (
    closest_by_index,
    coplanar_times,
    earliest_contact,
    may_become_coplanar,
)


@njit(cache=True)
def _apart(x0, x1, first, second, gap):
    """Are the boxes of the motions x0 -> x1 of the vertex sets `first` and `second` (index
    tuples) more than `gap` apart along some axis? A cheap test before the exact one."""
    for d in range(3):
        lo1, hi1 = x0[first[0], d], x0[first[0], d]
        for i in first:
            lo1, hi1 = min(lo1, x0[i, d], x1[i, d]), max(hi1, x0[i, d], x1[i, d])
        lo2, hi2 = x0[second[0], d], x0[second[0], d]
        for i in second:
            lo2, hi2 = min(lo2, x0[i, d], x1[i, d]), max(hi2, x0[i, d], x1[i, d])
        if lo1 > hi2 + gap or lo2 > hi1 + gap:
            return True
    return False


@njit(cache=True)
def vf_proximity(x, tris, cand_v, cand_t, radius):
    """Candidate vertex-triangle pairs closer than `radius`, the vertex above or below the triangle
    (not beside it within the same surface):
    vertex, triangle, weights (k, 3), distance, unit direction from the triangle to the vertex."""
    pv, pt, pw, pd, pn = _lists()
    for q in range(cand_v.shape[0]):
        i, k = cand_v[q], cand_t[q]
        if _apart(x, x, (i,), (tris[k, 0], tris[k, 1], tris[k, 2]), radius):
            continue
        wa, wb, wc, d = closest_by_index(x, i, x, tris[k, 0], tris[k, 1], tris[k, 2])
        if d >= radius:
            continue
        p = x[i]
        a, b, c = x[tris[k, 0]], x[tris[k, 1]], x[tris[k, 2]]
        q_ = wa * a + wb * b + wc * c
        fn = np.cross(b - a, c - a)
        fn = fn / np.sqrt((fn * fn).sum())
        n = (p - q_) / d if d > 1e-12 else fn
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
def vf_ccd(x0, x1, tris, cand_v, cand_t, tol):
    """Earliest crossing of each vertex through a cloth triangle (either side) over x0 -> x1, among
    candidate pairs grouped by vertex: vertex, triangle, weights at contact, time, unit normal
    towards the vertex's starting side."""
    pv, pt, pw, pd, pn = _lists()
    roots = np.empty(3)
    m = cand_v.shape[0]
    q = 0
    while q < m:
        i = cand_v[q]
        end = q
        while end < m and cand_v[end] == i:
            end += 1
        best, best_k, best_w, best_n = 2.0, -1, np.zeros(3), np.zeros(3)
        for r in range(q, end):
            k = cand_t[r]
            ia, ib, ic = tris[k, 0], tris[k, 1], tris[k, 2]
            if _apart(x0, x1, (i,), (ia, ib, ic), tol) or not may_become_coplanar(
                    x0, x1, i, x0, x1, ia, x0, x1, ib, x0, x1, ic):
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
        q = end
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
def segment_params(a, b, c, e, f):
    """Segment parameters (s, u) in [0, 1] of the closest points from the dot products
    a = d1.d1, b = d1.d2, c = d1.r, e = d2.d2, f = d2.r (d1, d2 the segments, r = p0 - q0;
    Ericson 5.1.9)."""
    if a <= 1e-300 and e <= 1e-300:
        return 0.0, 0.0
    if a <= 1e-300:
        return 0.0, min(max(f / e, 0.0), 1.0)
    if e <= 1e-300:
        return min(max(-c / a, 0.0), 1.0), 0.0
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
def segment_closest(p0, p1, q0, q1):
    """Parameters (s, u) in [0, 1] of the closest points of segments p0p1 and q0q1 (Ericson 5.1.9)."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    return segment_params(d1 @ d1, d1 @ d2, d1 @ r, d2 @ d2, d2 @ r)


@njit(cache=True)
def earliest_edge_contact(a0, a1, b0, b1, c0, c1, d0, d1, before, roots, tol):
    """First time t < `before` at which the moving segments a b and c d are coplanar (from either
    side) with their closest points within tol; returns (t, s, u), t = -1 if none. `roots` is
    scratch (3,)."""
    best, bs, bu = before, 0.0, 0.0
    for flip in range(2):
        if flip == 0:
            m = coplanar_times(d0, d1, a0, a1, b0, b1, c0, c1, roots)
        else:
            m = coplanar_times(d0, d1, a0, a1, c0, c1, b0, b1, roots)
        for r in range(m):
            t = roots[r]
            if t >= best:
                break
            a = a0 + t * (a1 - a0)
            b = b0 + t * (b1 - b0)
            c = c0 + t * (c1 - c0)
            d = d0 + t * (d1 - d0)
            s, u = segment_closest(a, b, c, d)
            gap = (a + s * (b - a)) - (c + u * (d - c))
            if gap @ gap <= tol * tol:
                best, bs, bu = t, s, u
                break
    return (best if best < before else -1.0), bs, bu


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
        if _apart(x0, x1, (ia, ib), (ic, id_), tol) or not may_become_coplanar(
                x0, x1, id_, x0, x1, ia, x0, x1, ib, x0, x1, ic):
            continue
        best, bs, bu = earliest_edge_contact(x0[ia], x1[ia], x0[ib], x1[ib], x0[ic], x1[ic], x0[id_],
                                             x1[id_], 2.0, roots, tol)
        if best >= 0.0:
            first.append(e1[k])
            second.append(e2[k])
            ss.append(bs)
            uu.append(bu)
            tt.append(best)
    return (np.array(first, dtype=np.int64), np.array(second, dtype=np.int64), np.array(ss),
            np.array(uu), np.array(tt))


@njit(cache=True)
def _face_normal(x, ia, ib, ic):
    """(b - a) x (c - a) of triangle x[ia] x[ib] x[ic], not normalised, in scalars."""
    ux, uy, uz = x[ib, 0] - x[ia, 0], x[ib, 1] - x[ia, 1], x[ib, 2] - x[ia, 2]
    vx, vy, vz = x[ic, 0] - x[ia, 0], x[ic, 1] - x[ia, 1], x[ic, 2] - x[ia, 2]
    return uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx


@njit(cache=True)
def ee_proximity(x, edges, tris, edge_tri, e1, e2, radius):
    """Candidate edge pairs closer than `radius` at interior points of both, not side by side
    within one surface (|n . face normal| >= 0.5 for the face normal of the first edge's triangle
    edge_tri[e1]): (e1, e2, s, u, unit n from the second edge's point to the first's)."""
    first, second, ss, uu = _edge_pair_lists()
    nn = [np.zeros(3)]
    nn.pop()
    for k in range(e1.shape[0]):
        ia, ib = edges[e1[k], 0], edges[e1[k], 1]
        ic, id_ = edges[e2[k], 0], edges[e2[k], 1]
        if _apart(x, x, (ia, ib), (ic, id_), radius):
            continue
        # in scalars, by index: row views and temporary vectors cost numba a heap operation each
        a = b = c = e = f = 0.0
        for j in range(3):
            d1, d2, r = x[ib, j] - x[ia, j], x[id_, j] - x[ic, j], x[ia, j] - x[ic, j]
            a += d1 * d1
            b += d1 * d2
            c += d1 * r
            e += d2 * d2
            f += d2 * r
        s, u = segment_params(a, b, c, e, f)
        if not (1e-6 < s < 1.0 - 1e-6 and 1e-6 < u < 1.0 - 1e-6):
            continue  # closest at an end point: a vertex-triangle contact covers it
        gx = x[ia, 0] + s * (x[ib, 0] - x[ia, 0]) - x[ic, 0] - u * (x[id_, 0] - x[ic, 0])
        gy = x[ia, 1] + s * (x[ib, 1] - x[ia, 1]) - x[ic, 1] - u * (x[id_, 1] - x[ic, 1])
        gz = x[ia, 2] + s * (x[ib, 2] - x[ia, 2]) - x[ic, 2] - u * (x[id_, 2] - x[ic, 2])
        d = np.sqrt(gx * gx + gy * gy + gz * gz)
        if d >= radius or d <= 1e-12:
            continue
        t = edge_tri[e1[k]]
        fx, fy, fz = _face_normal(x, tris[t, 0], tris[t, 1], tris[t, 2])
        if abs(gx * fx + gy * fy + gz * fz) < 0.5 * d * np.sqrt(fx * fx + fy * fy + fz * fz):
            continue
        n = np.array([gx, gy, gz]) / d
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
