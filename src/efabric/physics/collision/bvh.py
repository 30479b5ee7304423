"""Bounding volume hierarchy over a mesh's triangles: built once on the topology (median splits of
the centroids at build time), refitted to new boxes every query, and traversed against itself to
list the overlapping triangle pairs (the usual cloth broad phase: the mesh's neighbourhoods stay
neighbourhoods as it deforms, so a refitted tree stays tight)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _build(centroids):
    """Binary tree with one triangle per leaf; children are numbered after their parent.
    Returns (left, right, leaf triangle or -1)."""
    m = centroids.shape[0]
    n_nodes = max(2 * m - 1, 1)
    order = np.arange(m)
    left = np.full(n_nodes, -1, dtype=np.int64)
    right = np.full(n_nodes, -1, dtype=np.int64)
    first = np.zeros(n_nodes, dtype=np.int64)
    last = np.zeros(n_nodes, dtype=np.int64)
    last[0] = m
    count = 1
    stack = [0]
    while len(stack):
        node = stack.pop()
        s, e = first[node], last[node]
        if e - s <= 1:
            continue
        idx = order[s:e]
        spread = np.empty(3)
        for d in range(3):
            spread[d] = centroids[idx, d].max() - centroids[idx, d].min()
        axis = np.argmax(spread)
        order[s:e] = idx[np.argsort(centroids[idx, axis])]
        mid = (s + e) // 2
        left[node], right[node] = count, count + 1
        first[count], last[count] = s, mid
        first[count + 1], last[count + 1] = mid, e
        stack.append(count)
        stack.append(count + 1)
        count += 2
    leaf = np.where(left < 0, order[np.minimum(first, m - 1)], -1)
    return left, right, leaf


@njit(cache=True)
def refit(left, right, leaf, lo, hi):
    """Node boxes from the triangles' boxes lo, hi (m, 3), children before parents."""
    n_nodes = left.shape[0]
    nlo = np.empty((n_nodes, 3))
    nhi = np.empty((n_nodes, 3))
    for node in range(n_nodes - 1, -1, -1):
        if leaf[node] >= 0:
            nlo[node] = lo[leaf[node]]
            nhi[node] = hi[leaf[node]]
        else:
            a, b = left[node], right[node]
            for d in range(3):
                nlo[node, d] = min(nlo[a, d], nlo[b, d])
                nhi[node, d] = max(nhi[a, d], nhi[b, d])
    return nlo, nhi


@njit(cache=True)
def _traverse(left, right, leaf, nlo, nhi, out, stack):
    """Fill `out` with the overlapping leaf pairs; returns their count, or -1 if `out` or the
    scratch `stack` is too small (buffers are not grown inside the loop: that costs numba
    reference counting on every iteration)."""
    found = 0
    stack[0, 0], stack[0, 1] = 0, 0
    top = 1
    while top > 0:
        top -= 1
        a, b = stack[top, 0], stack[top, 1]
        if top + 3 > stack.shape[0]:
            return -1
        if a == b:
            if leaf[a] < 0:
                stack[top, 0], stack[top, 1] = left[a], left[a]
                stack[top + 1, 0], stack[top + 1, 1] = right[a], right[a]
                stack[top + 2, 0], stack[top + 2, 1] = left[a], right[a]
                top += 3
            continue
        if (nlo[a, 0] > nhi[b, 0] or nlo[b, 0] > nhi[a, 0] or nlo[a, 1] > nhi[b, 1]
                or nlo[b, 1] > nhi[a, 1] or nlo[a, 2] > nhi[b, 2] or nlo[b, 2] > nhi[a, 2]):
            continue
        if leaf[a] >= 0 and leaf[b] >= 0:
            if found == out.shape[0]:
                return -1
            out[found, 0], out[found, 1] = leaf[a], leaf[b]
            found += 1
        elif leaf[b] >= 0 or (leaf[a] < 0 and _size(nlo, nhi, a) >= _size(nlo, nhi, b)):
            stack[top, 0], stack[top, 1] = left[a], b
            stack[top + 1, 0], stack[top + 1, 1] = right[a], b
            top += 2
        else:
            stack[top, 0], stack[top, 1] = a, left[b]
            stack[top + 1, 0], stack[top + 1, 1] = a, right[b]
            top += 2
    return found


@njit(cache=True)
def self_overlaps(left, right, leaf, nlo, nhi):
    """Pairs (t1, t2) of different triangles whose boxes overlap, each pair once."""
    cap = max(16 * leaf.shape[0], 64)
    while True:
        out = np.empty((cap, 2), dtype=np.int64)
        stack = np.empty((cap, 2), dtype=np.int64)
        found = _traverse(left, right, leaf, nlo, nhi, out, stack)
        if found >= 0:
            return out[:found, 0].copy(), out[:found, 1].copy()
        cap *= 2


@njit(cache=True)
def _size(nlo, nhi, node):
    return (nhi[node, 0] - nlo[node, 0]) + (nhi[node, 1] - nlo[node, 1]) + (nhi[node, 2] - nlo[node, 2])


class TriangleTree:
    """The hierarchy of triangles (m, 3) laid out by their centroids at `vertices` (n, 3) m."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray):
        centroids = np.ascontiguousarray(np.asarray(vertices, dtype=float)[triangles].mean(axis=1))
        self.left, self.right, self.leaf = _build(centroids)

    def overlapping_pairs(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pairs of different triangles whose boxes lo, hi (m, 3) overlap, each once."""
        nlo, nhi = refit(self.left, self.right, self.leaf, lo, hi)
        return self_overlaps(self.left, self.right, self.leaf, nlo, nhi)
