"""Clamped boundary edges: ghost hinges to a clamp point beyond each edge."""

from __future__ import annotations

import numpy as np

from efabric.errors import PatternError
from efabric.physics.model import ClothModel


def clamp_hinges(model: ClothModel, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    """Clamp points that hold each boundary edge's triangle at its plane in positions x: the
    triangle's opposite vertex reflected through the edge line."""
    ghost, _ = clamp_hinges(model, np.asarray(edges, dtype=np.int64))
    a, b, p = x[ghost[:, 0]], x[ghost[:, 1]], x[ghost[:, 2]]
    e = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    foot = a + np.sum((p - a) * e, axis=1, keepdims=True) * e
    return 2.0 * foot - p
