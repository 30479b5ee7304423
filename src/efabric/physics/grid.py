"""Structured triangle meshes of rectangular specimens, for rigs, tests and benchmarks."""

from __future__ import annotations

import numpy as np


def rectangle_mesh(
    length: float, width: float, nx: int, ny: int, pattern: str = "alternating"
) -> tuple[np.ndarray, np.ndarray]:
    """A length x width rectangle (x along length) with nx x ny cells: (vertices (n, 2), triangles).

    pattern "alternating" flips the diagonal in a checkerboard (no preferred direction),
    "right" uses one diagonal everywhere.
    """
    if nx < 1 or ny < 1:
        raise ValueError("nx and ny must be at least 1")
    xs = np.linspace(0.0, length, nx + 1)
    ys = np.linspace(0.0, width, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    verts = np.column_stack([gx.ravel(), gy.ravel()])
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = i * (ny + 1) + j
    b = (i + 1) * (ny + 1) + j
    c = (i + 1) * (ny + 1) + j + 1
    d = i * (ny + 1) + j + 1
    if pattern == "right":
        flip = np.zeros_like(a, dtype=bool)
    elif pattern == "alternating":
        flip = (i + j) % 2 == 1
    else:
        raise ValueError(f"unknown pattern {pattern!r}")
    t1 = np.where(flip[:, None], np.column_stack([a, b, d]), np.column_stack([a, b, c]))
    t2 = np.where(flip[:, None], np.column_stack([b, c, d]), np.column_stack([a, c, d]))
    return verts, np.concatenate([t1, t2])


def roll_onto_cylinder(points: np.ndarray, radius: float, angle: float) -> np.ndarray:
    """Flat points (n, 2) rolled isometrically onto a cylinder of that radius (m) curving along
    the in-plane direction `angle` (rad), rising towards +z: (n, 3)."""
    d = np.array([np.cos(angle), np.sin(angle)])
    o = np.array([-d[1], d[0]])
    s, w = points @ d, points @ o
    out = np.zeros((len(points), 3))
    out[:, :2] = np.outer(radius * np.sin(s / radius), d) + np.outer(w, o)
    out[:, 2] = radius * (1.0 - np.cos(s / radius))
    return out
