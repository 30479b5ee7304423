"""Lossless parallelogram prediction of per-vertex integer data over a triangle mesh (Touma-Gotsman style).

Each vertex is predicted from vertices decoded before it: x_a + x_b - x_c across a neighbouring
triangle (a, b, c), else from one decoded neighbour, else from zero (the first vertex of a component).
The order depends only on the topology, so the decoder rebuilds it (compiled loops, Numba).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class Predictors:
    """Predictor vertices (a, b, c) per vertex (index n means "zero") and the decoding order."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    order: np.ndarray


def _corner_pairs(tris: np.ndarray) -> np.ndarray:
    """For each corner (3 t + k): the corner of another triangle across the edge opposite it, or -1."""
    ea = tris[:, [1, 2, 0]].ravel()
    eb = tris[:, [2, 0, 1]].ravel()
    key = np.minimum(ea, eb).astype(np.int64) * (int(tris.max()) + 1) + np.maximum(ea, eb)
    order = np.argsort(key, kind="stable")
    out = np.full(len(key), -1, np.int64)
    same = key[order[1:]] == key[order[:-1]]
    first, second = order[:-1][same], order[1:][same]
    out[first] = second
    out[second] = first
    return out


@njit(cache=True)
def _grow(tris, mate, vstart, vcorners, n, a, b, c, done):  # pragma: no cover - compiled
    """Greedy order: parallelograms whenever possible, else one single-neighbour step, else a seed."""
    queue = np.empty(n, np.int64)
    head = 0
    tail = 0
    assigned = 0
    while assigned < n:
        if head == tail:  # nothing predictable by parallelogram: take a single step or a new seed
            best, best_score, best_from = -1, -1, -1
            for corner in range(tris.shape[0] * 3):
                t, k = corner // 3, corner % 3
                v = tris[t, k]
                if done[v]:
                    continue
                va, vb = tris[t, (k + 1) % 3], tris[t, (k + 2) % 3]
                score = int(done[va]) + int(done[vb])
                if score > best_score or (score == best_score and score > 0 and v < best):
                    best, best_score, best_from = v, score, va if done[va] else vb
            if best_score <= 0:
                for v in range(n):
                    if not done[v]:
                        best = v
                        break
            else:
                a[best] = best_from
                b[best] = best_from
                c[best] = best_from
            done[best] = True
            assigned += 1
            queue[tail] = best
            tail += 1
        u = queue[head]
        head += 1
        for j in range(vstart[u], vstart[u + 1]):
            corner = vcorners[j]
            t = corner // 3
            for k in range(3):  # corners of a triangle around u, and the corners facing u's triangle
                for cc in (3 * t + k, mate[3 * t + k]):
                    if cc < 0:
                        continue
                    tt, kk = cc // 3, cc % 3
                    v = tris[tt, kk]
                    if done[v]:
                        continue
                    va, vb = tris[tt, (kk + 1) % 3], tris[tt, (kk + 2) % 3]
                    m = mate[cc]
                    if m < 0 or not (done[va] and done[vb]):
                        continue
                    vc = tris[m // 3, m % 3]
                    if not done[vc]:
                        continue
                    a[v], b[v], c[v] = va, vb, vc
                    done[v] = True
                    assigned += 1
                    queue[tail] = v
                    tail += 1
    return queue


def predictors(triangles: np.ndarray, n: int) -> Predictors:
    """Deterministic decoding order and predictors for n vertices; depends only on the topology."""
    tris = np.asarray(triangles, np.int64).reshape(-1, 3)
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    a, b, c = (np.full(n, n, np.int64) for _ in range(3))
    if n == 0:
        return Predictors(a, b, c, np.zeros(0, np.int64))
    mate = _corner_pairs(tris) if len(tris) else np.zeros(0, np.int64)
    corner_v = tris.ravel()
    vcorners = np.argsort(corner_v, kind="stable")
    vstart = np.searchsorted(corner_v[vcorners], np.arange(n + 1))
    order = _grow(tris, mate, vstart, vcorners, n, a, b, c, np.zeros(n + 1, np.bool_))
    return Predictors(a, b, c, order)


def residuals(values: np.ndarray, p: Predictors) -> np.ndarray:
    """Integer values (n, ...) -> prediction residuals of the same shape."""
    ext = np.concatenate([values, np.zeros((1, *values.shape[1:]), values.dtype)])
    return values - (ext[p.a] + ext[p.b] - ext[p.c])


def reconstruct(res: np.ndarray, p: Predictors) -> np.ndarray:
    """Inverse of residuals, vertex by vertex in the decoding order (integer arrays)."""
    rows = np.ascontiguousarray(res.reshape(len(res), -1), dtype=np.int64)
    return _reconstruct_rows(rows, p.order, p.a, p.b, p.c).reshape(res.shape)


@njit(cache=True)
def _reconstruct_rows(res, order, a, b, c):  # pragma: no cover - compiled
    n, k = res.shape
    out = np.zeros((n + 1, k), np.int64)
    for v in order:
        av, bv, cv = a[v], b[v], c[v]
        for j in range(k):
            out[v, j] = res[v, j] + out[av, j] + out[bv, j] - out[cv, j]
    return out[:n]
