"""Lossless parallelogram prediction of per-vertex integer data over a triangle mesh (Touma-Gotsman style).

Each vertex is predicted from vertices decoded before it: x_a + x_b - x_c across a neighbouring
triangle (a, b, c), else from one decoded neighbour, else from zero (the first vertex of a component).
Vertices are grouped in generations that decode together, so decoding is a short loop of array ops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Predictors:
    """Predictor vertices (a, b, c) per vertex, index n meaning "zero", and the decoding generations."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    generations: list[np.ndarray]


def _across(tris: np.ndarray) -> np.ndarray:
    """For corner k of each triangle: the third vertex of another triangle on the opposite edge, or -1."""
    m = len(tris)
    ea = tris[:, [1, 2, 0]].ravel()
    eb = tris[:, [2, 0, 1]].ravel()
    opp = tris.ravel()
    key = np.minimum(ea, eb).astype(np.int64) * (int(tris.max()) + 1) + np.maximum(ea, eb)
    order = np.argsort(key, kind="stable")
    out = np.full(3 * m, -1, np.int64)
    same = key[order[1:]] == key[order[:-1]]
    first, second = order[:-1][same], order[1:][same]
    out[first] = opp[second]
    out[second] = opp[first]
    return out.reshape(m, 3)


def predictors(triangles: np.ndarray, n: int) -> Predictors:
    """Deterministic decoding order and predictors for n vertices; depends only on the topology."""
    tris = np.asarray(triangles, np.int64).reshape(-1, 3)
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    a = np.full(n, n, np.int64)
    b = np.full(n, n, np.int64)
    c = np.full(n, n, np.int64)
    done = np.zeros(n + 1, bool)
    done[n] = True
    generations: list[np.ndarray] = []
    across = _across(tris) if len(tris) else np.zeros((0, 3), np.int64)
    corner_v = tris.ravel()
    corner_a = tris[:, [1, 2, 0]].ravel()
    corner_b = tris[:, [2, 0, 1]].ravel()
    corner_c = across.ravel()
    remaining = n
    while remaining:
        va, vb = done[corner_a], done[corner_b]
        open_v = ~done[corner_v]
        par = open_v & va & vb & (corner_c >= 0) & done[np.where(corner_c >= 0, corner_c, n)]
        if par.any():
            order = np.lexsort((corner_v,))[::-1]  # reversed so that fancy assignment keeps the first corner
            idx = order[par[order]]
            gen = np.unique(corner_v[idx])
            a[corner_v[idx]] = corner_a[idx]
            b[corner_v[idx]] = corner_b[idx]
            c[corner_v[idx]] = corner_c[idx]
        else:  # grow by a single vertex predicted from one neighbour, or start a new component at zero
            one = np.flatnonzero(open_v & (va | vb))
            if len(one):  # prefer completing a triangle, so that parallelograms can start from it
                k = one[np.lexsort((corner_v[one], ~(va[one] & vb[one])))[0]]
                gen = corner_v[k : k + 1]
                a[gen] = b[gen] = c[gen] = corner_a[k] if va[k] else corner_b[k]
            else:
                gen = np.flatnonzero(~done[:n])[:1]
        done[gen] = True
        generations.append(gen)
        remaining -= len(gen)
    return Predictors(a, b, c, generations)


def residuals(values: np.ndarray, p: Predictors) -> np.ndarray:
    """Integer values (n, ...) -> prediction residuals of the same shape."""
    ext = np.concatenate([values, np.zeros((1, *values.shape[1:]), values.dtype)])
    return values - (ext[p.a] + ext[p.b] - ext[p.c])


def reconstruct(res: np.ndarray, p: Predictors) -> np.ndarray:
    """Inverse of residuals: decode generation by generation."""
    out = np.zeros((len(res) + 1, *res.shape[1:]), res.dtype)
    for gen in p.generations:
        out[gen] = res[gen] + out[p.a[gen]] + out[p.b[gen]] - out[p.c[gen]]
    return out[:-1]
