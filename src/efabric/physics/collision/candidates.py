"""Broad phase of cloth self-collision: vertex-triangle and edge-edge pairs whose padded motion
boxes overlap, kept while later motions stay inside the boxes (one broad phase serves the
begin-of-step proximity, the end-of-step proximity, its CCD rounds and the recheck).

A pair whose points come within 2 r of each other somewhere along motions x_a -> x_b has
overlapping boxes [min(x_a, x_b) - r, max(x_a, x_b) + r] on its vertices; if every vertex's
such box lies inside the box it had at the broad phase, the pair is in the lists. The pairs come
from the overlapping triangle pairs of a refitted hierarchy (`bvh.TriangleTree`): each vertex
and each edge is owned by one of its triangles, and a triangle pair lists the owned vertices of
each against the other triangle and the owned edges of one against those of the other, so that
every pair is listed once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.bvh import TriangleTree


@njit(cache=True)
def _union_boxes(lo, hi, simplices):
    """Boxes (k, 3) of simplices (here triangles) from their vertices' boxes."""
    k, s = simplices.shape
    out_lo = np.empty((k, 3))
    out_hi = np.empty((k, 3))
    for e in range(k):
        for d in range(3):
            a, b = lo[simplices[e, 0], d], hi[simplices[e, 0], d]
            for j in range(1, s):
                a = min(a, lo[simplices[e, j], d])
                b = max(b, hi[simplices[e, j], d])
            out_lo[e, d], out_hi[e, d] = a, b
    return out_lo, out_hi


@njit(cache=True)
def _overlap(lo, hi, i, tlo, thi, k):
    """Does box i of (lo, hi) overlap box k of (tlo, thi)? (indices, not row views: a view costs
    numba a reference count)"""
    for d in range(3):
        if lo[i, d] > thi[k, d] or tlo[k, d] > hi[i, d]:
            return False
    return True


@njit(cache=True)
def _edges_overlap(lo, hi, ia, ib, ic, id_):
    """Do the boxes of edges (ia, ib) and (ic, id_), unions of their vertices' boxes, overlap?"""
    for d in range(3):
        if (min(lo[ia, d], lo[ib, d]) > max(hi[ic, d], hi[id_, d])
                or min(lo[ic, d], lo[id_, d]) > max(hi[ia, d], hi[ib, d])):
            return False
    return True


@njit(cache=True)
def _fill_pairs(lo, hi, tlo, thi, tris, edges, t1, t2, v_start, v_owned, e_start, e_owned, vt, ee):
    """Write the (vertex, triangle) pairs into vt and the (edge, edge) pairs into ee; returns their
    counts, or -1 where a buffer is too small."""
    nv = ne = 0
    for q in range(t1.shape[0]):
        for side in range(2):
            a, b = (t1[q], t2[q]) if side == 0 else (t2[q], t1[q])
            for j in range(v_start[a], v_start[a + 1]):
                i = v_owned[j]
                if (tris[b, 0] != i and tris[b, 1] != i and tris[b, 2] != i
                        and _overlap(lo, hi, i, tlo, thi, b)):
                    if nv == vt.shape[0]:
                        return -1, ne
                    vt[nv, 0], vt[nv, 1] = i, b
                    nv += 1
        for j in range(e_start[t1[q]], e_start[t1[q] + 1]):
            e = e_owned[j]
            ia, ib = edges[e, 0], edges[e, 1]
            for k in range(e_start[t2[q]], e_start[t2[q] + 1]):
                g = e_owned[k]
                ic, id_ = edges[g, 0], edges[g, 1]
                if ic == ia or ic == ib or id_ == ia or id_ == ib:
                    continue
                if _edges_overlap(lo, hi, ia, ib, ic, id_):
                    if ne == ee.shape[0]:
                        return nv, -1
                    ee[ne, 0], ee[ne, 1] = min(e, g), max(e, g)
                    ne += 1
    return nv, ne


@njit(cache=True)
def _pair_lists(lo, hi, tlo, thi, tris, edges, t1, t2, v_start, v_owned, e_start, e_owned):
    """From overlapping triangle pairs (t1, t2): (vertex, triangle) pairs, the vertex not a corner,
    and (edge, edge) pairs (first < second, no shared vertex) whose boxes overlap, both sorted."""
    cap_v = cap_e = 2 * t1.shape[0] + 64
    while True:
        vt = np.empty((cap_v, 2), dtype=np.int64)
        ee = np.empty((cap_e, 2), dtype=np.int64)
        nv, ne = _fill_pairs(lo, hi, tlo, thi, tris, edges, t1, t2, v_start, v_owned, e_start,
                             e_owned, vt, ee)
        if nv >= 0 and ne >= 0:
            break
        cap_v, cap_e = (2 * cap_v if nv < 0 else cap_v), (2 * cap_e if ne < 0 else cap_e)
    # in the order of (vertex, triangle) and (first, second) edge: the impulses are applied one
    # after another, and the CCD takes each vertex's earliest contact over its group
    vt_first, vt_second = _sorted_pairs(vt, nv, lo.shape[0], tris.shape[0])
    ee_first, ee_second = _sorted_pairs(ee, ne, edges.shape[0], edges.shape[0])
    return vt_first, vt_second, ee_first, ee_second


@njit(cache=True)
def _counting_pass(src, count, key, size):
    """Rows src[:count] stably ordered by column `key` (values below size)."""
    start = np.zeros(size + 1, dtype=np.int64)
    for j in range(count):
        start[src[j, key] + 1] += 1
    for k in range(size):
        start[k + 1] += start[k]
    out = np.empty((count, 2), dtype=np.int64)
    for j in range(count):
        k = src[j, key]
        out[start[k], 0], out[start[k], 1] = src[j, 0], src[j, 1]
        start[k] += 1
    return out


@njit(cache=True)
def _sorted_pairs(pairs, count, n_first, n_second):
    """The first `count` rows of pairs ordered by (first, second): two stable counting passes
    (least significant key first), linear in count (an argsort of a million keys takes 0.1 s)."""
    out = _counting_pass(_counting_pass(pairs, count, 1, n_second), count, 0, n_first)
    return out[:, 0].copy(), out[:, 1].copy()


def _owned(owner: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR lists of the items each of m triangles owns: start (m + 1,), items."""
    items = np.flatnonzero(owner >= 0)
    items = items[np.argsort(owner[items], kind="stable")]
    start = np.zeros(m + 1, dtype=np.int64)
    np.add.at(start, owner[items] + 1, 1)
    return np.cumsum(start), items.astype(np.int64)


@njit(cache=True)
def _inside(lo, hi, xa, xb, reach):
    """Does every vertex's box [min(xa, xb) - reach, max(xa, xb) + reach] lie in [lo, hi]?"""
    for i in range(xa.shape[0]):
        for d in range(3):
            a, b = xa[i, d], xb[i, d]
            if min(a, b) - reach < lo[i, d] or max(a, b) + reach > hi[i, d]:
                return False
    return True


class SelfBroadPhase:
    """The static part of the self-collision broad phase of a cloth with n vertices, triangles
    (m, 3), edges (e, 2) and one triangle of each edge (e,). The hierarchy is laid out at the
    positions of the first sweep. A vertex in no triangle takes part in no pair."""

    def __init__(self, n: int, triangles: np.ndarray, edges: np.ndarray, edge_triangle: np.ndarray):
        self.tris = np.ascontiguousarray(triangles, dtype=np.int64)
        self.edges = np.ascontiguousarray(edges, dtype=np.int64)
        self.tree: TriangleTree | None = None
        m = len(self.tris)
        owner = np.full(n, m, dtype=np.int64)
        np.minimum.at(owner, self.tris.ravel(), np.repeat(np.arange(m), 3))
        self.v_start, self.v_owned = _owned(np.where(owner < m, owner, -1), m)
        self.e_start, self.e_owned = _owned(np.asarray(edge_triangle, dtype=np.int64), m)

    def sweep(self, xa: np.ndarray, xb: np.ndarray, pad: float) -> SweptCandidates:
        """The candidate pairs of the motions xa -> xb (n, 3) m, each vertex box padded by `pad` m."""
        if self.tree is None:
            self.tree = TriangleTree(xa, self.tris)
        lo = np.minimum(xa, xb) - pad
        hi = np.maximum(xa, xb) + pad
        tlo, thi = _union_boxes(lo, hi, self.tris)
        t1, t2 = self.tree.overlapping_pairs(tlo, thi)
        lists = _pair_lists(lo, hi, tlo, thi, self.tris, self.edges, t1, t2, self.v_start,
                            self.v_owned, self.e_start, self.e_owned)
        return SweptCandidates(lo, hi, *lists)


class SweptCandidates:
    """Candidate pairs for motions inside the vertex boxes lo, hi (n, 3) m: vertex-triangle
    (vt_vertex sorted, vt_triangle) and edge-edge (ee_first < ee_second)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, vt_vertex: np.ndarray, vt_triangle: np.ndarray,
                 ee_first: np.ndarray, ee_second: np.ndarray):
        self.lo, self.hi = lo, hi
        self.vt_vertex, self.vt_triangle = vt_vertex, vt_triangle
        self.ee_first, self.ee_second = ee_first, ee_second

    def covers(self, xa: np.ndarray, xb: np.ndarray, reach: float) -> bool:
        """True if every pair coming within 2 reach m along the motions xa -> xb is in the lists."""
        return len(xa) == len(self.lo) and bool(_inside(self.lo, self.hi, xa, xb, reach))
