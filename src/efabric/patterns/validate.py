"""Geometric checks of a piece outline: enough points, non-zero area, no self-intersection."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.pieces import polygon_area

# An outline whose area is below this fraction of its bounding-box area is degenerate.
ZERO_AREA_RATIO = 1e-9


def candidate_pairs(lo: np.ndarray, hi: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j), i != j, of boxes [lo, hi] that overlap within `pad` (sweep along x).

    Boxes are sorted by their left side; box k can only meet the boxes after it whose left side is
    left of its right side, found by one binary search each.
    """
    order = np.argsort(lo[:, 0], kind="stable")
    left = lo[order, 0]
    stop = np.searchsorted(left, hi[order, 0] + pad, side="right")
    counts = np.maximum(stop - np.arange(len(order)) - 1, 0)
    first = np.repeat(np.arange(len(order)), counts)
    second = first + 1 + (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts))
    i, j = order[first], order[second]
    keep = (lo[i, 1] <= hi[j, 1] + pad) & (lo[j, 1] <= hi[i, 1] + pad)
    return i[keep], j[keep]


def segment_crossings(loop: np.ndarray) -> list[tuple[int, int]]:
    """Pairs (i, j), i < j, of non-adjacent edges of a closed polygon that touch or cross.

    Edge i joins vertex i to vertex i+1 (wrapping); orientation tests on the pairs whose bounding
    boxes overlap (`candidate_pairs`), so the cost grows with n log n for ordinary outlines.
    """
    p = np.asarray(loop, dtype=float)
    n = len(p)
    a, b = p, np.roll(p, -1, axis=0)
    scale = float(np.ptp(p, axis=0).max()) or 1.0
    eps = 1e-12 * scale * scale
    i, j = candidate_pairs(np.minimum(a, b), np.maximum(a, b), 1e-12 * scale)
    i, j = np.minimum(i, j), np.maximum(i, j)
    far = (j - i > 1) & ~((i == 0) & (j == n - 1))
    ii, jj = i[far], j[far]
    d1 = _orient(a[ii], b[ii], a[jj])
    d2 = _orient(a[ii], b[ii], b[jj])
    d3 = _orient(a[jj], b[jj], a[ii])
    d4 = _orient(a[jj], b[jj], b[ii])
    cross = (d1 * d2 <= eps * eps) & (d3 * d4 <= eps * eps)
    # collinear but disjoint segments pass the sign test; the boxes excluded most, check the rest
    collinear = (np.abs(d1) <= eps) & (np.abs(d2) <= eps)
    if np.any(collinear):
        cross &= ~collinear | _collinear_overlap(a[ii], b[ii], a[jj], b[jj])
    order = np.lexsort((jj[cross], ii[cross]))
    return list(zip(ii[cross][order].tolist(), jj[cross][order].tolist(), strict=True))


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles (a, b, c), row-wise."""
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _collinear_overlap(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Whether collinear segments ab and cd share a point (projection onto ab)."""
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    L2 = np.where(L2 > 0, L2, 1.0)
    tc = np.einsum("ij,ij->i", c - a, ab) / L2
    td = np.einsum("ij,ij->i", d - a, ab) / L2
    return (np.maximum(tc, td) >= 0.0) & (np.minimum(tc, td) <= 1.0)


def check_outline(piece_name: str, outline: np.ndarray, path: str | Path | None = None) -> None:
    """Raise PatternError naming the file and piece if the closed outline has under 3 points, zero area
    or crosses itself."""
    p = np.asarray(outline, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise PatternError("outline needs at least 3 points", path=path, item=piece_name)
    if not np.all(np.isfinite(p)):
        raise PatternError("outline has non-finite coordinates", path=path, item=piece_name)
    extent = np.ptp(p, axis=0)
    spread = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    area = abs(polygon_area(p))
    if spread[1] <= ZERO_AREA_RATIO * spread[0]:
        raise PatternError(
            f"zero-area outline (all points on a line, {area:.3g} m^2)", path=path, item=piece_name
        )
    crossings = segment_crossings(p)
    if crossings:
        i, j = crossings[0]
        x, y = p[i]
        raise PatternError(
            f"outline intersects itself: edge {i} (from {x:.6g}, {y:.6g} m) meets edge {j}"
            f" ({len(crossings)} crossing(s))",
            path=path,
            item=piece_name,
        )
    if area <= ZERO_AREA_RATIO * max(float(extent[0] * extent[1]), float(extent.max()) ** 2):
        raise PatternError(f"zero-area outline ({area:.3g} m^2)", path=path, item=piece_name)
