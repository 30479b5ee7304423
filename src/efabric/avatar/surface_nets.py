"""Iso-surface extraction by naive surface nets (Gibson 1998), in Numba.

Chosen over marching cubes because it needs no 256-case table and gives well-shaped, smooth
triangles: one vertex per sign-changing cell, one quad per sign-changing grid edge.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_CORNERS = np.array([[i, j, k] for k in (0, 1) for j in (0, 1) for i in (0, 1)], dtype=np.int64)
_EDGES = np.array([[a, b] for a in range(8) for b in range(a + 1, 8)
                   if np.abs(_CORNERS[a] - _CORNERS[b]).sum() == 1], dtype=np.int64)


@njit(cache=True)
def _nets(f, origin, h, corners, edges):
    nx, ny, nz = f.shape
    index = np.full((nx - 1, ny - 1, nz - 1), -1, dtype=np.int64)
    verts = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            for k in range(nz - 1):
                inside = 0
                for c in range(8):
                    if f[i + corners[c, 0], j + corners[c, 1], k + corners[c, 2]] < 0.0:
                        inside += 1
                if inside == 0 or inside == 8:
                    continue
                acc = np.zeros(3)
                m = 0
                for e in range(edges.shape[0]):
                    ca, cb = corners[edges[e, 0]], corners[edges[e, 1]]
                    fa = f[i + ca[0], j + ca[1], k + ca[2]]
                    fb = f[i + cb[0], j + cb[1], k + cb[2]]
                    if (fa < 0.0) != (fb < 0.0):
                        t = fa / (fa - fb)
                        for d in range(3):
                            acc[d] += ca[d] + t * (cb[d] - ca[d])
                        m += 1
                index[i, j, k] = len(verts)
                verts.append(origin + h * (np.array([i, j, k]) + acc / m))
    quads = []
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        for i in range(1, nx - 1):
            for j in range(1, ny - 1):
                for k in range(1, nz - 1):
                    p = np.array([i, j, k])
                    q = p.copy()
                    q[axis] += 1
                    if q[axis] >= f.shape[axis]:
                        continue
                    fa = f[p[0], p[1], p[2]]
                    fb = f[q[0], q[1], q[2]]
                    if (fa < 0.0) == (fb < 0.0):
                        continue
                    ring = np.empty(4, dtype=np.int64)
                    for r, (du, dw) in enumerate(((-1, -1), (0, -1), (0, 0), (-1, 0))):
                        c = p.copy()
                        c[u] += du
                        c[w] += dw
                        ring[r] = index[c[0], c[1], c[2]]
                    if fa < 0.0:
                        quads.append(ring)
                    else:
                        quads.append(ring[::-1].copy())
    out_v = np.empty((len(verts), 3))
    for n in range(len(verts)):
        out_v[n] = verts[n]
    out_q = np.empty((len(quads), 4), dtype=np.int64)
    for n in range(len(quads)):
        out_q[n] = quads[n]
    return out_v, out_q


def surface_nets(values: np.ndarray, origin: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh (vertices m, faces outward) of {f < 0} sampled on a grid (nx, ny, nz).

    The field must be positive on the grid's boundary. Quads are split along the shorter diagonal.
    """
    v, q = _nets(np.ascontiguousarray(values, dtype=float), np.asarray(origin, dtype=float),
                 float(spacing), _CORNERS, _EDGES)
    d02 = np.linalg.norm(v[q[:, 0]] - v[q[:, 2]], axis=1)
    d13 = np.linalg.norm(v[q[:, 1]] - v[q[:, 3]], axis=1)
    short = (d02 <= d13)[:, None]
    t1 = np.where(short, q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(short, q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return v, np.concatenate([t1, t2])
