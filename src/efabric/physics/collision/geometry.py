"""Narrow-phase geometry in Numba: closest points, pseudo-normals, segment-triangle and CCD tests."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _closest_weights(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Barycentric weights (wa, wb, wc) of the point of triangle abc closest to p, in scalars.

    Voronoi-region walk of Ericson, Real-Time Collision Detection (2005) 5.1.5; weights that
    are exactly zero mark the edge or vertex region (used to pick the pseudo-normal).
    """
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    d1 = abx * (px - ax) + aby * (py - ay) + abz * (pz - az)
    d2 = acx * (px - ax) + acy * (py - ay) + acz * (pz - az)
    if d1 <= 0.0 and d2 <= 0.0:
        return 1.0, 0.0, 0.0
    d3 = abx * (px - bx) + aby * (py - by) + abz * (pz - bz)
    d4 = acx * (px - bx) + acy * (py - by) + acz * (pz - bz)
    if d3 >= 0.0 and d4 <= d3:
        return 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        return 1.0 - t, t, 0.0
    d5 = abx * (px - cx) + aby * (py - cy) + abz * (pz - cz)
    d6 = acx * (px - cx) + acy * (py - cy) + acz * (pz - cz)
    if d6 >= 0.0 and d5 <= d6:
        return 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        return 1.0 - t, 0.0, t
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 0.0, 1.0 - t, t
    s = 1.0 / (va + vb + vc)
    return 1.0 - (vb + vc) * s, vb * s, vc * s


@njit(cache=True)
def closest_on_triangle(p, a, b, c):
    """Barycentric weights (wa, wb, wc) of the point of triangle abc closest to p (Ericson 5.1.5)."""
    return _closest_weights(p[0], p[1], p[2], a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2])


@njit(cache=True)
def closest_by_index(P, i, V, ia, ib, ic):
    """Weights (wa, wb, wc) and distance of the point of triangle V[ia] V[ib] V[ic] closest to
    P[i], by index: row views and temporary vectors cost numba a heap operation each, and this
    runs for every candidate pair."""
    wa, wb, wc = _closest_weights(P[i, 0], P[i, 1], P[i, 2], V[ia, 0], V[ia, 1], V[ia, 2],
                                  V[ib, 0], V[ib, 1], V[ib, 2], V[ic, 0], V[ic, 1], V[ic, 2])
    d2 = 0.0
    for k in range(3):
        g = P[i, k] - (wa * V[ia, k] + wb * V[ib, k] + wc * V[ic, k])
        d2 += g * g
    return wa, wb, wc, np.sqrt(d2)


@njit(cache=True)
def pseudo_normal(k, wa, wb, wc, tris, face_n, edge_n, vert_n):
    """Face, edge or vertex pseudo-normal of triangle k at the region given by the weights.

    Baerentzen & Aanaes (2005): the sign of (p - q) . n_pseudo tells inside from outside.
    """
    zeros = (wa == 0.0) + (wb == 0.0) + (wc == 0.0)
    if zeros == 0:
        return face_n[k]
    if zeros == 1:
        if wc == 0.0:
            return edge_n[k, 0]
        if wa == 0.0:
            return edge_n[k, 1]
        return edge_n[k, 2]
    if wa != 0.0:
        return vert_n[tris[k, 0]]
    if wb != 0.0:
        return vert_n[tris[k, 1]]
    return vert_n[tris[k, 2]]


def edge_index(tris: np.ndarray) -> np.ndarray:
    """Undirected edge index (3m,) of the half-edges: all ab first, then all bc, then all ca."""
    half = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    _, inverse = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True)
    return inverse.ravel()


def mesh_normals(
    vertices: np.ndarray, tris: np.ndarray, edges: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit face normals (m, 3), edge normals (m, 3, 3) for edges ab, bc, ca, angle-weighted vertex normals.

    `edges` is edge_index(tris), passed in when the same mesh is updated every step.
    """
    a, b, c = (vertices[tris[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    face = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    m = len(tris)
    inverse = edge_index(tris) if edges is None else edges
    summed = np.zeros((inverse.max() + 1, 3))
    np.add.at(summed, inverse, np.tile(face, (3, 1)))
    edge = summed[inverse]
    edge /= np.maximum(np.linalg.norm(edge, axis=1, keepdims=True), 1e-300)
    edge = edge.reshape(3, m, 3).transpose(1, 0, 2).copy()
    vert = np.zeros_like(vertices, dtype=float)
    corners = (a, b, c)
    for k in range(3):
        u = corners[(k + 1) % 3] - corners[k]
        w = corners[(k + 2) % 3] - corners[k]
        cosang = np.einsum("ij,ij->i", u, w) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
        np.add.at(vert, tris[:, k], face * np.arccos(np.clip(cosang, -1, 1))[:, None])
    vert /= np.maximum(np.linalg.norm(vert, axis=1, keepdims=True), 1e-300)
    return face, edge, vert


@njit(cache=True)
def segment_hits_triangle(p, q, a, b, c) -> bool:
    """Does the closed segment pq cross triangle abc (Moller-Trumbore, edges inclusive)?

    A segment (nearly) in the triangle's plane touches rather than crosses it: not counted."""
    e1 = b - a
    e2 = c - a
    d = q - p
    h = np.cross(d, e2)
    det = e1 @ h
    if abs(det) <= 1e-9 * np.sqrt((e1 @ e1) * (e2 @ e2) * (d @ d)):
        return False
    inv = 1.0 / det
    s = p - a
    u = (s @ h) * inv
    if u < 0.0 or u > 1.0:
        return False
    qq = np.cross(s, e1)
    v = (d @ qq) * inv
    if v < 0.0 or u + v > 1.0:
        return False
    t = (e2 @ qq) * inv
    return 0.0 <= t <= 1.0


@njit(cache=True)
def _cubic(c0, c1, c2, c3, t):
    return ((c3 * t + c2) * t + c1) * t + c0


@njit(cache=True)
def _triple_product_coefficients(p0x, p0y, p0z, p1x, p1y, p1z, a0x, a0y, a0z, a1x, a1y, a1z,
                                 b0x, b0y, b0z, b1x, b1y, b1z, c0x, c0y, c0z, c1x, c1y, c1z):
    """Coefficients (k0, k1, k2, k3) in t of ((b-a) x (c-a)) . (p-a), the points moving linearly
    from *0 to *1 over t in [0, 1] (Provot 1997). Scalars: this runs for every candidate pair, and
    a row view or temporary vector costs numba a heap operation."""
    ax, ay, az = b0x - a0x, b0y - a0y, b0z - a0z
    bx, by, bz = c0x - a0x, c0y - a0y, c0z - a0z
    cx, cy, cz = p0x - a0x, p0y - a0y, p0z - a0z
    dax, day, daz = b1x - a1x - ax, b1y - a1y - ay, b1z - a1z - az
    dbx, dby, dbz = c1x - a1x - bx, c1y - a1y - by, c1z - a1z - bz
    dcx, dcy, dcz = p1x - a1x - cx, p1y - a1y - cy, p1z - a1z - cz
    # A x B, dA x B + A x dB, dA x dB
    abx, aby, abz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    mx = (day * bz - daz * by) + (ay * dbz - az * dby)
    my = (daz * bx - dax * bz) + (az * dbx - ax * dbz)
    mz = (dax * by - day * bx) + (ax * dby - ay * dbx)
    ddx, ddy, ddz = day * dbz - daz * dby, daz * dbx - dax * dbz, dax * dby - day * dbx
    k0 = abx * cx + aby * cy + abz * cz
    k1 = mx * cx + my * cy + mz * cz + abx * dcx + aby * dcy + abz * dcz
    k2 = ddx * cx + ddy * cy + ddz * cz + mx * dcx + my * dcy + mz * dcz
    k3 = ddx * dcx + ddy * dcy + ddz * dcz
    return k0, k1, k2, k3


@njit(cache=True)
def _no_root(k0, k1, k2, k3):
    """Is the cubic k0 + k1 t + k2 t^2 + k3 t^3 of one strict sign on [0, 1]? Its Bernstein
    coefficients all are, by more than the rounding of evaluating it (so the root search could
    not find a sign change either)."""
    b1 = k0 + k1 / 3.0
    b2 = b1 + (k1 + k2) / 3.0
    b3 = k0 + k1 + k2 + k3
    margin = 1e-14 * (abs(k0) + abs(k1) + abs(k2) + abs(k3))
    lo = min(min(k0, b1), min(b2, b3))
    hi = max(max(k0, b1), max(b2, b3))
    return lo > margin or hi < -margin


@njit(cache=True)
def may_become_coplanar(P0, P1, ip, A0, A1, ia, B0, B1, ib, C0, C1, ic):
    """Can point P[ip] enter the plane of triangle A[ia] B[ib] C[ic] from either side while each
    moves linearly from X0[i] to X1[i]? False is exact (no sign change of the triple product):
    the cheap by-index test that rejects most candidate pairs before `coplanar_times`."""
    k0, k1, k2, k3 = _triple_product_coefficients(
        P0[ip, 0], P0[ip, 1], P0[ip, 2], P1[ip, 0], P1[ip, 1], P1[ip, 2],
        A0[ia, 0], A0[ia, 1], A0[ia, 2], A1[ia, 0], A1[ia, 1], A1[ia, 2],
        B0[ib, 0], B0[ib, 1], B0[ib, 2], B1[ib, 0], B1[ib, 1], B1[ib, 2],
        C0[ic, 0], C0[ic, 1], C0[ic, 2], C1[ic, 0], C1[ic, 1], C1[ic, 2])
    return not _no_root(k0, k1, k2, k3)


@njit(cache=True)
def coplanar_times(p0, p1, a0, a1, b0, b1, c0, c1, out):
    """Times t in [0, 1] (ascending, into `out`; returns how many) at which the point
    p(t) enters the plane of triangle a(t) b(t) c(t) from its front side, all moving linearly.

    The triple product ((b-a) x (c-a)) . (p-a) is a cubic in t (Provot 1997); its roots are
    bracketed between the critical points and refined by bisection.
    """
    k0, k1, k2, k3 = _triple_product_coefficients(
        p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], a0[0], a0[1], a0[2], a1[0], a1[1], a1[2],
        b0[0], b0[1], b0[2], b1[0], b1[1], b1[2], c0[0], c0[1], c0[2], c1[0], c1[1], c1[2])
    if _no_root(k0, k1, k2, k3):
        return 0
    # critical points in (0, 1) split [0, 1] into monotone pieces (c1 <= c2; 2.0 = none)
    c1, c2 = 2.0, 2.0
    qa, qb, qc = 3.0 * k3, 2.0 * k2, k1
    if abs(qa) > 1e-300:
        disc = qb * qb - 4.0 * qa * qc
        if disc > 0.0:
            r = np.sqrt(disc)
            s1, s2 = (-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa)
            lo_s, hi_s = min(s1, s2), max(s1, s2)
            if 0.0 < lo_s < 1.0:
                c1 = lo_s
            if 0.0 < hi_s < 1.0:
                if c1 == 2.0:
                    c1 = hi_s
                else:
                    c2 = hi_s
    elif abs(qb) > 1e-300:
        s1 = -qc / qb
        if 0.0 < s1 < 1.0:
            c1 = s1
    found = 0
    lo = 0.0
    for piece in range(3):
        hi = c1 if piece == 0 else (c2 if piece == 1 else 1.0)
        if hi > 1.0:
            hi = 1.0
        if hi <= lo and piece < 2:
            continue
        flo, fhi = _cubic(k0, k1, k2, k3, lo), _cubic(k0, k1, k2, k3, hi)
        if flo >= 0.0 and fhi <= 0.0 and flo != fhi:
            a, b = lo, hi
            for _ in range(50):
                mid = 0.5 * (a + b)
                if _cubic(k0, k1, k2, k3, mid) > 0.0:
                    a = mid
                else:
                    b = mid
            out[found] = b
            found += 1
        lo = hi
        if lo >= 1.0:
            break
    return found


@njit(cache=True)
def earliest_contact(p0, p1, a0, a1, b0, b1, c0, c1, before, roots, tol):
    """First time t < `before` at which the moving point touches the moving triangle from its
    front (within tol); returns (t, wa, wb, wc), t = -1 if none. `roots` is scratch (3,)."""
    m = coplanar_times(p0, p1, a0, a1, b0, b1, c0, c1, roots)
    for r in range(m):
        t = roots[r]
        if t >= before:
            break
        p = p0 + t * (p1 - p0)
        a = a0 + t * (a1 - a0)
        b = b0 + t * (b1 - b0)
        c = c0 + t * (c1 - c0)
        wa, wb, wc = closest_on_triangle(p, a, b, c)
        q = wa * a + wb * b + wc * c
        if ((p - q) ** 2).sum() <= tol * tol:
            return t, wa, wb, wc
    return -1.0, 0.0, 0.0, 0.0
