"""Numba kernels of the hinge bending: hinge angles, their derivatives, the rosette product and the
force and Jacobian scatter. One file, since Numba's cache does not see changes in callees elsewhere."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _skew_entry(a, r, c):
    """Entry (r, c) of [a]_x, the matrix with [a]_x b = a x b."""
    if r == c:
        return 0.0
    k = 3 - r - c
    return -a[k] if (r + 1) % 3 == c else a[k]


@njit(cache=True)
def _side_hessian(x0, x1, p, sign, opp, hess, vec, da, dn, pw):
    """Add triangle (x0, x1, p)'s part of -d2 theta/dx2 into hess (4, 3, 4, 3); vec, da, dn, pw: scratch.

    Its -d theta/dx_i = alpha_i w, w = n/|n|^2, n = sign e x (p - x0), alpha = ((p-x1).e, -(p-x0).e, e.e)/|e|.
    """
    e, q, r, n, w, eh = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5]
    for c in range(3):
        e[c], q[c], r[c] = x1[c] - x0[c], p[c] - x0[c], p[c] - x1[c]
    length = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    n[0] = sign * (e[1] * q[2] - e[2] * q[1])
    n[1] = sign * (e[2] * q[0] - e[0] * q[2])
    n[2] = sign * (e[0] * q[1] - e[1] * q[0])
    nn = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
    re = r[0] * e[0] + r[1] * e[1] + r[2] * e[2]
    qe = q[0] * e[0] + q[1] * e[1] + q[2] * e[2]
    alpha = vec[6]
    alpha[0], alpha[1], alpha[2] = re / length, -qe / length, length
    for c in range(3):
        w[c], eh[c] = n[c] / nn, e[c] / length
    # d alpha_i/dx_j (local vertices 0, 1, 2 = x0, x1, p) from d(q.e/|e|) = eh.dq + ((q - (q.eh) eh)/|e|).de
    for c in range(3):
        gq = eh[c]
        ger = (r[c] - re / length * eh[c]) / length
        geq = (q[c] - qe / length * eh[c]) / length
        da[0, 0, c], da[0, 1, c], da[0, 2, c] = -ger, -gq + ger, gq
        da[1, 0, c], da[1, 1, c], da[1, 2, c] = gq + geq, -geq, -gq
        da[2, 0, c], da[2, 1, c], da[2, 2, c] = -eh[c], eh[c], 0.0
    # d n/dx_j = sign ([q]_x - [e]_x, -[q]_x, [e]_x), and d w/dn = (I - 2 n n^T/|n|^2)/|n|^2
    for a in range(3):
        for b in range(3):
            sq, se = _skew_entry(q, a, b), _skew_entry(e, a, b)
            dn[0, a, b], dn[1, a, b], dn[2, a, b] = sign * (sq - se), -sign * sq, sign * se
            pw[a, b] = ((1.0 if a == b else 0.0) - 2.0 * n[a] * n[b] / nn) / nn
    for j in range(3):
        vj = j if j < 2 else opp
        for a in range(3):
            for b in range(3):
                dw = pw[a, 0] * dn[j, 0, b] + pw[a, 1] * dn[j, 1, b] + pw[a, 2] * dn[j, 2, b]
                for i in range(3):
                    vi = i if i < 2 else opp
                    hess[vi, a, vj, b] += w[a] * da[i, j, b] + alpha[i] * dw


@njit(cache=True)
def _dihedral_hessian(x0, x1, x2, x3, hess, vec, da, dn, pw):
    """-d2 theta/dx2 (4, 3, 4, 3) of the hinge x0-x1 into hess (Bridson et al. 2003 form)."""
    hess[:] = 0.0
    _side_hessian(x0, x1, x2, 1.0, 2, hess, vec, da, dn, pw)
    _side_hessian(x0, x1, x3, -1.0, 3, hess, vec, da, dn, pw)


@njit(cache=True)
def _gradient_into(x, idx, g):
    """theta and d theta/dx into g (4, 3) without temporaries (the force and PSD path)."""
    p0, p1, p2, p3 = x[idx[0]], x[idx[1]], x[idx[2]], x[idx[3]]
    e0, e1, e2 = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    a0, a1, a2 = p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]
    b0, b1, b2 = p3[0] - p0[0], p3[1] - p0[1], p3[2] - p0[2]
    na0, na1, na2 = e1 * a2 - e2 * a1, e2 * a0 - e0 * a2, e0 * a1 - e1 * a0
    nb0, nb1, nb2 = b1 * e2 - b2 * e1, b2 * e0 - b0 * e2, b0 * e1 - b1 * e0
    ll = e0 * e0 + e1 * e1 + e2 * e2
    length = np.sqrt(ll)
    qa = na0 * na0 + na1 * na1 + na2 * na2
    qb = nb0 * nb0 + nb1 * nb1 + nb2 * nb2
    c0, c1, c2 = na1 * nb2 - na2 * nb1, na2 * nb0 - na0 * nb2, na0 * nb1 - na1 * nb0
    theta = np.arctan2((c0 * e0 + c1 * e1 + c2 * e2) / length, na0 * nb0 + na1 * nb1 + na2 * nb2)
    ae = a0 * e0 + a1 * e1 + a2 * e2
    be = b0 * e0 + b1 * e1 + b2 * e2
    # alpha coefficients of n/|n|^2 per vertex (see _side_hessian); the overall sign makes g = d theta/dx
    ka = (-(ae - ll) / length, ae / length, -length)
    kb = (-(be - ll) / length, be / length, -length)
    na = (na0 / qa, na1 / qa, na2 / qa)
    nb = (nb0 / qb, nb1 / qb, nb2 / qb)
    for c in range(3):
        g[0, c] = ka[0] * na[c] + kb[0] * nb[c]
        g[1, c] = ka[1] * na[c] + kb[1] * nb[c]
        g[2, c] = ka[2] * na[c]
        g[3, c] = kb[2] * nb[c]
    return theta


@njit(cache=True)
def hinge_gradients(x, hinges, grads):
    """Hinge angles (h,) and their gradients into grads (h, 4, 3)."""
    out = np.empty(len(hinges))
    for h in range(len(hinges)):
        out[h] = _gradient_into(x, hinges[h], grads[h])
    return out


@njit(cache=True)
def rosette_curvatures(theta, tri_hinges, cmap):
    """Curvature tensors k_T = C_T theta_T (m, 3); free edges (-1) contribute nothing."""
    out = np.zeros((len(tri_hinges), 3))
    for t in range(len(tri_hinges)):
        for i in range(3):
            h = tri_hinges[t, i]
            if h >= 0:
                for c in range(3):
                    out[t, c] += cmap[t, c, i] * theta[h]
    return out


@njit(cache=True)
def hinge_forces(hinges, tri_hinges, cmap, area, moment, grads, n_free, forces):
    """Hinge moments dE/dtheta_e = sum_T A_T (C_T^T M_T)_e, and forces -dE/dtheta_e grad theta_e."""
    hinge_moment = np.zeros(len(hinges))
    for t in range(len(tri_hinges)):
        for i in range(3):
            h = tri_hinges[t, i]
            if h >= 0:
                hinge_moment[h] += area[t] * (cmap[t, 0, i] * moment[t, 0] + cmap[t, 1, i] * moment[t, 1]
                                              + cmap[t, 2, i] * moment[t, 2])
    for h in range(len(hinges)):
        for a in range(4):
            v = hinges[h, a]
            if v < n_free:
                for c in range(3):
                    forces[v, c] -= hinge_moment[h] * grads[h, a, c]
    return hinge_moment


@njit(cache=True)
def hinge_curvature_terms(x, hinges, home, slots, csr, n_free, moment, data):
    """Add -moment_h * d2 theta_h/dx2 of every hinge to the CSR data, through the patch of the
    hinge's home triangle (home (h, 2): triangle, local edge); clamp points carry nothing."""
    hess = np.zeros((4, 3, 4, 3))
    vec, da, dn, pw = np.zeros((7, 3)), np.zeros((3, 3, 3)), np.zeros((3, 3, 3)), np.zeros((3, 3))
    for h in range(len(hinges)):
        idx = hinges[h]
        t, i = home[h, 0], home[h, 1]
        _dihedral_hessian(x[idx[0]], x[idx[1]], x[idx[2]], x[idx[3]], hess, vec, da, dn, pw)
        for a in range(4):
            if idx[a] >= n_free:
                continue
            ra = 3 * slots[t, i, a]
            for b in range(4):
                if idx[b] >= n_free:
                    continue
                cb = 3 * slots[t, i, b]
                for r in range(3):
                    for c in range(3):
                        data[csr[t, ra + r, cb + c]] += moment[h] * hess[a, r, b, c]


@njit(cache=True)
def patch_terms(grads, hinges, tri_hinges, slots, csr, n_free, coupling, data):
    """Add -sum_ij G_ij grad theta_i grad theta_j^T of every triangle (coupling G (m, 3, 3)) to the CSR data.

    slots (m, 3, 4): each hinge vertex's slot in the triangle's six-vertex patch; csr (m, 18, 18): data index.
    """
    for t in range(len(tri_hinges)):
        for i in range(3):
            hi = tri_hinges[t, i]
            if hi < 0:
                continue
            for j in range(3):
                hj = tri_hinges[t, j]
                if hj < 0:
                    continue
                g = coupling[t, i, j]
                for a in range(4):
                    if hinges[hi, a] >= n_free:
                        continue
                    ra = 3 * slots[t, i, a]
                    for b in range(4):
                        if hinges[hj, b] >= n_free:
                            continue
                        cb = 3 * slots[t, j, b]
                        for r in range(3):
                            ga = g * grads[hi, a, r]
                            for c in range(3):
                                data[csr[t, ra + r, cb + c]] -= ga * grads[hj, b, c]
