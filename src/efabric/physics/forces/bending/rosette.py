"""Curvature rosette of each triangle: the rest-geometry map k_T = C_T theta_T (Morley)."""

from __future__ import annotations

import numpy as np

from efabric.physics.forces.bending.plate import PlateLaw
from efabric.physics.model import ClothModel


def _rosette_columns(uv: np.ndarray) -> np.ndarray:
    """R (m, 3, 3) with k = R delta: column i = |e_i|/A (t1^2, t2^2, t1 t2) of edge i (opposite
    corner i), t_i the unit normal of that edge in the material frame."""
    e = np.stack([uv[:, 2] - uv[:, 1], uv[:, 0] - uv[:, 2], uv[:, 1] - uv[:, 0]], axis=1)
    length = np.linalg.norm(e, axis=2)
    t = np.stack([e[..., 1], -e[..., 0]], axis=-1) / length[..., None]
    area = 0.5 * np.abs(e[:, 2, 0] * e[:, 1, 1] - e[:, 2, 1] * e[:, 1, 0])
    cols = np.stack([t[..., 0] ** 2, t[..., 1] ** 2, t[..., 0] * t[..., 1]], axis=1)  # (m, 3, 3)
    return cols * (length / area[:, None])[:, None, :]


def _unfolded_neighbour(uv_t: np.ndarray, i: np.ndarray, uv_n: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The neighbour triangle (rest corners uv_n, its local edge j = our edge i) laid into our
    frame across edge i: (k, 3, 2) with the shared edge as its edge 0."""
    k = np.arange(len(i))
    a, b = uv_t[k, (i + 1) % 3], uv_t[k, (i + 2) % 3]
    an, bn, qn = uv_n[k, (j + 2) % 3], uv_n[k, (j + 1) % 3], uv_n[k, j]  # neighbour runs b -> a
    en = bn - an
    ln2 = np.sum(en * en, axis=1)
    s = np.sum((qn - an) * en, axis=1) / ln2
    height = np.abs(en[:, 0] * (qn - an)[:, 1] - en[:, 1] * (qn - an)[:, 0]) / np.sqrt(ln2)
    e = b - a
    le = np.linalg.norm(e, axis=1)
    outward = np.column_stack([e[:, 1], -e[:, 0]]) / le[:, None]
    q = a + s[:, None] * e + (height * le / np.sqrt(ln2))[:, None] * outward
    return np.stack([q, a, b], axis=1)


def curvature_maps(model: ClothModel, hinges: np.ndarray, hinge_tris: np.ndarray,
                   laws: list[PlateLaw]) -> tuple[np.ndarray, ...]:
    """Per triangle: its edges' hinges (m, 3; -1 free), curvature map C (m, 3, 3) with
    k = C theta, patch slots (m, 3, 4) and patch vertices (m, 6; clamp points >= n)."""
    tris = model.triangles
    m = len(tris)
    uv = model.rest_tri_uv
    rinv = np.linalg.inv(_rosette_columns(uv))
    tri_hinges = np.full((m, 3), -1, dtype=np.int64)
    rows = np.zeros((m, 3, 3))
    slots = np.zeros((m, 3, 4), dtype=np.int64)
    patch = np.concatenate([tris, tris], axis=1)
    # theta > 0 bends away from the normals when the hinge's first triangle runs e0 -> e1
    first = tris[hinge_tris[:, 0]]
    at = np.argmax(first == hinges[:, :1], axis=1)
    sign = np.where(first[np.arange(len(hinges)), (at + 1) % 3] == hinges[:, 1], -1.0, 1.0)
    for side in range(2):
        t = hinge_tris[:, side]
        real = t >= 0
        h = np.flatnonzero(real)
        t = t[real]
        corners = tris[t]
        own, other = hinges[h, 2 + side], hinges[h, 3 - side]
        i = np.argmax(corners == own[:, None], axis=1)  # edge i is opposite our corner i
        tri_hinges[t, i] = h
        patch[t, 3 + i] = other
        row = rinv[t, i]
        neighbour = hinge_tris[h, 1 - side]
        inner = neighbour >= 0
        if np.any(inner):
            tn = neighbour[inner]
            j = np.argmax(tris[tn] == other[inner, None], axis=1)
            unfolded = _unfolded_neighbour(uv[t[inner]], i[inner], uv[tn], j)
            # half the equal split (theta = 2 delta_T) and half the quadratic-exact one
            row[inner] = 1.5 * row[inner] + 0.5 * np.linalg.inv(_rosette_columns(unfolded))[:, 0]
        rows[t, i] = sign[h, None] * row
        for a in range(4):
            v = hinges[h, a]
            slot = np.where(v == own, i, np.where(v == other, 3 + i,
                                                 np.argmax(corners == v[:, None], axis=1)))
            slots[t, i, a] = slot
    # k minimises sum D k^2 subject to rows . k = theta on the edges that have hinges
    # with D = L L^T and k = L^-T y: minimise |y|^2 subject to (rows L^-T) y = theta
    inv_lt = np.stack([np.linalg.inv(np.linalg.cholesky(law.stiffness())).T for law in laws])
    scale = inv_lt[model.tri_material]
    cmap = scale @ np.linalg.pinv(rows @ scale)
    return tri_hinges, cmap, slots, patch
