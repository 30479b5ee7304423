"""Bending as cantilever beams across shared edges (E-Fabric paper, section 3.1).

Each hinge (an edge shared by two triangles) is a beam of effective length d = (h0 + h1)/2,
h_i the rest heights of the triangles over the edge, bent by the dihedral angle theta:
curvature kappa = theta/d, moment M = B(phi) kappa with phi the bending direction (normal to
the edge in the material frame) and B(phi) from Material.bending_rigidity. The hinge energy is
|e| d W(kappa), W' = M, so the forces are its exact gradient (two opposite-vertex restoration
forces and two edge-vertex forces with zero total force and torque).

A clamped boundary edge is a hinge whose second triangle is a fixed "ghost" in the clamp
plane with zero height: d = h0/2, the full clamp spring 2B/h that keeps the tip-loaded
cantilever second-order accurate (physics-validation.md section 1.4).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from efabric.errors import PatternError
from efabric.physics.forces.base import ForceResult
from efabric.physics.material import Material
from efabric.physics.model import ClothModel
from efabric.physics.sparse import BlockPattern


@njit(cache=True)
def _skew(a: np.ndarray) -> np.ndarray:
    """[a]_x with [a]_x b = a x b."""
    m = np.zeros((3, 3))
    m[0, 1], m[0, 2] = -a[2], a[1]
    m[1, 0], m[1, 2] = a[2], -a[0]
    m[2, 0], m[2, 1] = -a[1], a[0]
    return m


@njit(cache=True)
def _angle(x0, x1, x2, x3):
    """Signed dihedral angle (rad, 0 when flat) of the hinge x0-x1 with opposite vertices x2, x3."""
    e = x1 - x0
    na = np.cross(e, x2 - x0)
    nb = np.cross(x3 - x0, e)
    s = np.dot(np.cross(na, nb), e) / np.sqrt(np.dot(e, e))
    return np.arctan2(s, np.dot(na, nb))


@njit(cache=True)
def _side(x0, x1, p, sign, opp, g, hess, want_hess):
    """Add one triangle's part of d theta/dx (g, (4,3)) and d2 theta/dx2 (hess, (4,3,4,3)).

    The triangle (x0, x1, p) has normal n = sign * e x (p - x0); its part of the gradient of
    vertex i is alpha_i n/|n|^2 (alpha = ((p-x1).e/|e|, -(p-x0).e/|e|, |e| at the opposite).
    """
    e = x1 - x0
    length = np.sqrt(np.dot(e, e))
    eh = e / length
    q = p - x0
    n = sign * np.cross(e, q)
    nn = np.dot(n, n)
    w = n / nn
    r = p - x1
    alpha = np.zeros(4)
    alpha[0] = np.dot(r, e) / length
    alpha[1] = -np.dot(q, e) / length
    alpha[opp] = length
    for i in range(4):
        g[i] += alpha[i] * w
    if not want_hess:
        return
    # d alpha_i / d x_j (3-vectors) from d(q.e/|e|) = (e/|e|).dq + ((q - (q.eh) eh)/|e|).de
    da = np.zeros((4, 4, 3))
    gq_r, ge_r = e / length, (r - np.dot(r, eh) * eh) / length
    da[0, opp] += gq_r
    da[0, 1] += -gq_r + ge_r
    da[0, 0] += -ge_r
    gq_q, ge_q = e / length, (q - np.dot(q, eh) * eh) / length
    da[1, opp] -= gq_q
    da[1, 1] -= ge_q
    da[1, 0] += gq_q + ge_q
    da[opp, 1] += eh
    da[opp, 0] -= eh
    # d n / d x_j, and d w / d n = (I - 2 n n^T/|n|^2)/|n|^2
    dn = np.zeros((4, 3, 3))
    sq, se = _skew(q), _skew(e)
    dn[0] = sign * (sq - se)
    dn[1] = -sign * sq
    dn[opp] = sign * se
    pw = (np.eye(3) - 2.0 * np.outer(n, n) / nn) / nn
    for j in range(4):
        dwj = pw @ dn[j]
        for i in range(4):
            hess[i, :, j, :] += np.outer(w, da[i, j]) + alpha[i] * dwj


@njit(cache=True)
def _dihedral(x0, x1, x2, x3, want_hess):
    """theta, d theta/dx (4,3) and, if asked, d2 theta/dx2 (4,3,4,3) (Bridson et al. 2003 form)."""
    g = np.zeros((4, 3))
    hess = np.zeros((4, 3, 4, 3))
    _side(x0, x1, x2, 1.0, 2, g, hess, want_hess)
    _side(x0, x1, x3, -1.0, 3, g, hess, want_hess)
    return _angle(x0, x1, x2, x3), -g, -hess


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
    # alpha coefficients of n/|n|^2 per vertex (see _side); the overall sign makes g = d theta/dx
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
def _angles(x, hinges):
    out = np.empty(len(hinges))
    g = np.zeros((4, 3))
    for h in range(len(hinges)):
        out[h] = _gradient_into(x, hinges[h], g)
    return out


@njit(cache=True)
def _hinge_terms(x, hinges, n_free, dedtheta, d2edtheta2, want_jac, psd, forces, blocks):
    """Forces -dE/dtheta grad theta into forces; minus the Hessian blocks (h, 12, 12), zero at ghosts."""
    exact = want_jac and not psd
    g = np.zeros((4, 3))
    hess = np.zeros((1, 1, 1, 1))
    for h in range(len(hinges)):
        idx = hinges[h]
        if exact:
            theta, g, hess = _dihedral(x[idx[0]], x[idx[1]], x[idx[2]], x[idx[3]], True)
        else:
            _gradient_into(x, idx, g)
        c1, c2 = dedtheta[h], d2edtheta2[h]
        for a in range(4):
            if idx[a] < n_free:
                for c in range(3):
                    forces[idx[a], c] -= c1 * g[a, c]
        if not want_jac:
            continue
        for a in range(4):
            if idx[a] >= n_free:
                continue
            for b in range(4):
                if idx[b] >= n_free:
                    continue
                for r in range(3):
                    for c in range(3):
                        val = c2 * g[a, r] * g[b, c]
                        if exact:
                            val += c1 * hess[a, r, b, c]
                        blocks[h, a * 3 + r, b * 3 + c] = -val


def _secant_rigidity(material: Material, kappa: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray,
                                                                                          np.ndarray]:
    """Moment M(kappa) and dM/dkappa blending the warp/weft/bias laws with the direction law.

    1/B(phi, kappa) = sum_i w_i / B_i(kappa), B_i = M_i(|kappa|)/|kappa| the secant rigidity of
    each measured curve (or the constant rigidity where none is given).
    """
    k = np.abs(kappa)
    small = k < 1e-12
    ks = np.where(small, 1e-12, k)
    inv, dinv = np.zeros_like(k), np.zeros_like(k)
    laws = ((material.moment_warp, material.bending_warp), (material.moment_weft, material.bending_weft),
            (material.moment_bias, material.bending_bias))
    for w, (curve, rigidity) in zip(weights.T, laws, strict=True):
        if curve is None:
            inv += w / rigidity
            continue
        slope = curve.slope(k)
        b = np.where(small, curve.slope(np.zeros_like(k)), curve.value(ks) / ks)
        db = np.where(small, 0.0, (slope - b) / ks)
        inv += w / b
        dinv -= w * db / b**2
    b = 1.0 / inv
    db = -dinv * b**2
    return b * kappa, b + k * db


class BendingForce:
    """Cantilever-beam hinge bending (ForceTerm) with an exact Jacobian.

    clamped_edges (k, 2): boundary edges held by a clamp; clamp_points (k, 3) or a function of
    time returning them: a point in the clamp plane beyond each edge (see `mirror_points`).
    psd=True drops the curvature term theta * d2theta of the Jacobian (Gauss-Newton, always
    negative semi-definite) for implicit solvers; the forces stay exact.
    """

    def __init__(
        self,
        model: ClothModel,
        *,
        clamped_edges: np.ndarray | None = None,
        clamp_points: np.ndarray | Callable[[float], np.ndarray] | None = None,
        psd: bool = False,
    ):
        self.n = model.n_vertices
        self.psd = psd
        self.materials = model.materials
        self.linear = all(m.moment_warp is None and m.moment_weft is None and m.moment_bias is None
                          for m in model.materials)
        hinges = model.hinges
        tris = model.hinge_triangles
        ghost = np.zeros((0, 4), dtype=np.int64)
        ghost_tri = np.zeros(0, dtype=np.int64)
        if clamped_edges is not None and len(clamped_edges):
            ghost, ghost_tri = _clamp_hinges(model, np.asarray(clamped_edges, dtype=np.int64))
            if clamp_points is None:
                raise PatternError("clamped edges need clamp points")
        self.clamp_points = clamp_points
        self.n_ghost = len(ghost)
        self.hinges = np.concatenate([hinges, ghost]).astype(np.int64)
        both = np.concatenate([tris, np.column_stack([ghost_tri, np.full(len(ghost_tri), -1)])])
        length, height, phi = _hinge_rest(model, self.hinges, both)
        self.length = length
        self.dual = 0.5 * (height[:, 0] + height[:, 1])
        # Per hinge: its material for each triangle, weights of the direction law.
        c2 = np.cos(phi) ** 2
        s2 = 1.0 - c2
        self.weights = np.stack([c2 * (c2 - s2), s2 * (s2 - c2), 4.0 * s2 * c2], axis=-1)  # (h, 2, 3)
        self.tri_mat = np.where(both >= 0, model.tri_material[np.maximum(both, 0)], -1)
        self.rigidity = None
        if self.linear:
            self.rigidity = self._moments(np.zeros(len(self.hinges)))[1]
        # Ghost clamp points carry zero blocks: map them onto their edge's first vertex.
        real = np.where(self.hinges < self.n, self.hinges, self.hinges[:, :1])
        self.pattern = BlockPattern(real, self.n)

    def _ghost_positions(self, t: float) -> np.ndarray:
        if self.n_ghost == 0:
            return np.zeros((0, 3))
        pts = self.clamp_points(t) if callable(self.clamp_points) else self.clamp_points
        return np.asarray(pts, dtype=float).reshape(self.n_ghost, 3)

    def _moments(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Moment and dM/dkappa per hinge, averaged over the two triangles' materials."""
        if self.rigidity is not None:
            return self.rigidity * kappa, self.rigidity
        m = np.zeros_like(kappa)
        dm = np.zeros_like(kappa)
        count = np.zeros_like(kappa)
        for side in range(2):
            for mi, material in enumerate(self.materials):
                sel = self.tri_mat[:, side] == mi
                if np.any(sel):
                    a, b = _secant_rigidity(material, kappa[sel], self.weights[sel, side])
                    m[sel] += a
                    dm[sel] += b
                    count[sel] += 1
        return m / count, dm / count

    def evaluate(self, x: np.ndarray, v: np.ndarray, t: float, jacobian: bool = False) -> ForceResult:
        xa = np.concatenate([np.asarray(x, dtype=float), self._ghost_positions(t)])
        theta = _angles(xa, self.hinges)
        kappa = theta / self.dual
        moment, stiffness = self._moments(kappa)
        work = 0.5 * stiffness * kappa**2 if self.linear else _moment_integral(self, kappa)
        energy = float(np.sum(self.length * self.dual * work))
        forces = np.zeros((self.n, 3))
        blocks = np.zeros((len(self.hinges) if jacobian else 0, 12, 12))
        # E = |e| d W(theta/d): dE/dtheta = |e| M, d2E/dtheta2 = |e| M'/d.
        _hinge_terms(xa, self.hinges, self.n, self.length * moment, self.length * stiffness / self.dual,
                     jacobian, self.psd, forces, blocks)
        dfdx = self.pattern.assemble(blocks) if jacobian else None
        return ForceResult(forces, dfdx, None, energy)


def _moment_integral(force: BendingForce, kappa: np.ndarray) -> np.ndarray:
    """W(kappa) = int_0^|kappa| M by 8-point Gauss-Legendre on each interval between the curves'
    break points (where the blended law is smooth)."""
    curves = [c for m in force.materials for c in (m.moment_warp, m.moment_weft, m.moment_bias)
              if c is not None]
    k = np.abs(kappa)
    breaks = np.unique(np.concatenate([[0.0], *[np.asarray(c.x) for c in curves], [np.inf]]))
    breaks = breaks[breaks >= 0]
    nodes, wts = np.polynomial.legendre.leggauss(8)
    total = np.zeros_like(k)
    for lo, hi in zip(breaks[:-1], breaks[1:], strict=True):
        a, b = np.minimum(k, lo), np.minimum(k, hi)
        for s, w in zip(0.5 * (nodes + 1.0), wts, strict=True):
            total += 0.5 * w * (b - a) * force._moments(a + s * (b - a))[0]
    return total


def _hinge_rest(model: ClothModel, hinges: np.ndarray, tris: np.ndarray):
    """Rest edge length, triangle heights over the edge (h, 2; 0 for a ghost) and bending angles."""
    h = len(hinges)
    length = np.zeros(h)
    height = np.zeros((h, 2))
    phi = np.zeros((h, 2))
    areas = model.rest_areas()
    for side in range(2):
        t = tris[:, side]
        real = t >= 0
        tt = np.maximum(t, 0)
        corners = model.triangles[tt]
        i0 = np.argmax(corners == hinges[:, 0:1], axis=1)
        i1 = np.argmax(corners == hinges[:, 1:2], axis=1)
        uv = model.rest_tri_uv[tt]
        e = uv[np.arange(h), i1] - uv[np.arange(h), i0]
        le = np.linalg.norm(e, axis=1)
        length += np.where(real, le, 0.0)
        height[:, side] = np.where(real, 2.0 * areas[tt] / np.maximum(le, 1e-300), 0.0)
        phi[:, side] = np.arctan2(e[:, 1], e[:, 0]) + 0.5 * np.pi
        if side == 1:
            phi[~real, 1] = phi[~real, 0]
    count = (tris >= 0).sum(axis=1)
    return length / count, height, phi


def _clamp_hinges(model: ClothModel, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hinges (v0, v1, opposite, ghost index) and their triangle for clamped boundary edges."""
    n = model.n_vertices
    key = np.sort(edges, axis=1)
    code = model.edges[:, 0] * n + model.edges[:, 1]
    want = key[:, 0] * n + key[:, 1]
    pos = np.searchsorted(code, want)
    pos = np.minimum(pos, len(code) - 1)
    bad = (code[pos] != want) | (model.edge_triangles[pos, 1] >= 0)
    if np.any(bad):
        raise PatternError(f"clamped edge {tuple(key[np.argmax(bad)])} is not a boundary edge of the mesh")
    tri = model.edge_triangles[pos, 0]
    corners = model.triangles[tri]
    opp = corners[(corners != key[:, 0:1]) & (corners != key[:, 1:2])]
    ghost = n + np.arange(len(edges))
    return np.column_stack([key[:, 0], key[:, 1], opp, ghost]).astype(np.int64), tri


def mirror_points(model: ClothModel, edges: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Clamp points that hold each boundary edge's triangle at its plane in positions x.

    The opposite vertex of each edge's triangle reflected through the edge line.
    """
    ghost, _ = _clamp_hinges(model, np.asarray(edges, dtype=np.int64))
    a, b, p = x[ghost[:, 0]], x[ghost[:, 1]], x[ghost[:, 2]]
    e = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    foot = a + np.sum((p - a) * e, axis=1, keepdims=True) * e
    return 2.0 * foot - p
