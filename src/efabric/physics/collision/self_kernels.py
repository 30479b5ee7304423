"""Numba kernels of cloth self-collision: vertex-triangle proximity, two-sided CCD, impulses."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import closest_on_triangle, earliest_contact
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
            q = wa * a + wb * b + wc * c
            d = np.sqrt(((p - q) ** 2).sum())
            if d >= radius:
                continue
            fn = np.cross(b - a, c - a)
            fn = fn / np.sqrt((fn * fn).sum())
            n = (p - q) / d if d > 1e-12 else fn
            if abs(n @ fn) < 0.5:
                continue  # beside the triangle in its own surface (a neighbour), not a layer above it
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
def apply_impulses(v, inv_mass, pv, pt, tris, w, n, target):
    """Inelastic vertex-triangle impulses, one pair after another (Bridson et al. 2002): the
    relative normal velocity of each pair is raised to at least target[k]; returns how many acted."""
    acted = 0
    for k in range(pv.shape[0]):
        i = pv[k]
        t3 = tris[pt[k]]
        vrel = v[i] - (w[k, 0] * v[t3[0]] + w[k, 1] * v[t3[1]] + w[k, 2] * v[t3[2]])
        vn = vrel @ n[k]
        if vn >= target[k]:
            continue
        denom = inv_mass[i] + (w[k, 0] ** 2 * inv_mass[t3[0]] + w[k, 1] ** 2 * inv_mass[t3[1]]
                               + w[k, 2] ** 2 * inv_mass[t3[2]])
        if denom <= 0.0:
            continue
        impulse = (target[k] - vn) / denom
        v[i] += impulse * inv_mass[i] * n[k]
        for c in range(3):
            v[t3[c]] -= impulse * w[k, c] * inv_mass[t3[c]] * n[k]
        acted += 1
    return acted
