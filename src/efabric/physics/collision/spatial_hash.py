"""Broad phase: a spatial hash grid of axis-aligned boxes (Teschner et al. 2003), in Numba.

Every box is entered in each grid cell it overlaps; a query visits the cells of its own box and
returns each candidate once. Rebuilding costs O(boxes) and is done once per step.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _bucket(ix: int, iy: int, iz: int, size: int) -> int:
    return ((ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)) % size


@njit(cache=True)
def _box_buckets(lo, hi, cell, size, out):
    """Buckets of the cells a box overlaps, into `out` (grown if needed); returns (out, count)."""
    ax, ay, az = int(np.floor(lo[0] / cell)), int(np.floor(lo[1] / cell)), int(np.floor(lo[2] / cell))
    bx, by, bz = int(np.floor(hi[0] / cell)), int(np.floor(hi[1] / cell)), int(np.floor(hi[2] / cell))
    need = (bx - ax + 1) * (by - ay + 1) * (bz - az + 1)
    if need > out.shape[0]:
        out = np.empty(need, dtype=np.int64)
    m = 0
    for ix in range(ax, bx + 1):
        for iy in range(ay, by + 1):
            for iz in range(az, bz + 1):
                out[m] = _bucket(ix, iy, iz, size)
                m += 1
    return out, m


@njit(cache=True)
def _build(lo, hi, cell, size):
    n = lo.shape[0]
    count = np.zeros(size + 1, dtype=np.int64)
    buckets = np.empty(64, dtype=np.int64)
    for k in range(n):
        buckets, m = _box_buckets(lo[k], hi[k], cell, size, buckets)
        for j in range(m):
            count[buckets[j] + 1] += 1
    start = np.cumsum(count)
    items = np.empty(start[-1], dtype=np.int64)
    fill = start[:-1].copy()
    for k in range(n):
        buckets, m = _box_buckets(lo[k], hi[k], cell, size, buckets)
        for j in range(m):
            items[fill[buckets[j]]] = k
            fill[buckets[j]] += 1
    return start, items


@njit(cache=True)
def query_box(qlo, qhi, lo, hi, cell, start, items, stamp, mark, out):
    """Write into `out` the boxes overlapping [qlo, qhi]; returns their count (stamp: scratch)."""
    size = start.shape[0] - 1
    # cell ranges in scalars (small temporary arrays cost a heap allocation each in Numba)
    ax, ay, az = int(np.floor(qlo[0] / cell)), int(np.floor(qlo[1] / cell)), int(np.floor(qlo[2] / cell))
    bx, by, bz = int(np.floor(qhi[0] / cell)), int(np.floor(qhi[1] / cell)), int(np.floor(qhi[2] / cell))
    found = 0
    for ix in range(ax, bx + 1):
        for iy in range(ay, by + 1):
            for iz in range(az, bz + 1):
                h = _bucket(ix, iy, iz, size)
                for j in range(start[h], start[h + 1]):
                    k = items[j]
                    if stamp[k] == mark:
                        continue
                    stamp[k] = mark
                    if (lo[k, 0] <= qhi[0] and hi[k, 0] >= qlo[0] and lo[k, 1] <= qhi[1]
                            and hi[k, 1] >= qlo[1] and lo[k, 2] <= qhi[2] and hi[k, 2] >= qlo[2]):
                        if found == out.shape[0]:
                            return -1
                        out[found] = k
                        found += 1
    return found


@njit(cache=True)
def _all_pairs(qlo, qhi, lo, hi, cell, start, items):
    n = qlo.shape[0]
    stamp = np.full(lo.shape[0], -1, dtype=np.int64)
    buf = np.empty(max(lo.shape[0], 1), dtype=np.int64)
    first = []
    second = []
    for i in range(n):
        found = query_box(qlo[i], qhi[i], lo, hi, cell, start, items, stamp, i, buf)
        for j in range(found):
            first.append(i)
            second.append(buf[j])
    return np.array(first, dtype=np.int64), np.array(second, dtype=np.int64)


def box_cell_size(lo: np.ndarray, hi: np.ndarray) -> float:
    """A cell edge about twice the mean box extent: few cells per box, few boxes per cell."""
    return max(2.0 * float(np.mean(np.max(hi - lo, axis=1))), 1e-6)


class SpatialHash:
    """Boxes lo, hi (k, 3) m hashed into cubic cells of edge `cell` m."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, cell: float | None = None):
        self.lo = np.ascontiguousarray(lo, dtype=np.float64)
        self.hi = np.ascontiguousarray(hi, dtype=np.float64)
        self.cell = box_cell_size(self.lo, self.hi) if cell is None else float(cell)
        size = max(2 * len(self.lo), 64)
        self.start, self.items = _build(self.lo, self.hi, self.cell, size)

    def pairs(self, qlo: np.ndarray, qhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All (query, box) index pairs whose boxes overlap, each once."""
        return _all_pairs(np.ascontiguousarray(qlo, dtype=np.float64),
                          np.ascontiguousarray(qhi, dtype=np.float64),
                          self.lo, self.hi, self.cell, self.start, self.items)


def triangle_boxes(vertices: np.ndarray, triangles: np.ndarray, margin: float = 0.0,
                   vertices_end: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Bounding boxes (lo, hi) of triangles, swept to `vertices_end` if given, grown by margin."""
    corners = vertices[triangles]
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    if vertices_end is not None:
        end = vertices_end[triangles]
        lo, hi = np.minimum(lo, end.min(axis=1)), np.maximum(hi, end.max(axis=1))
    return lo - margin, hi + margin
