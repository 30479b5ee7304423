"""Checks of a final state: cloth points inside the body, and intersecting cloth triangle pairs."""

from __future__ import annotations

import numpy as np
from numba import njit

from efabric.physics.collision.geometry import segment_hits_triangle
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes


@njit(cache=True)
def _crossing_parity(points, V, tris, cell):
    """Inside flags by the parity of crossings of the ray +x from each point; the triangles are
    binned by their (y, z) boxes on a 2D grid so each ray tests only its own cell's triangles."""
    ymin, zmin = V[:, 1].min(), V[:, 2].min()
    ny = int((V[:, 1].max() - ymin) / cell) + 1
    nz = int((V[:, 2].max() - zmin) / cell) + 1
    count = np.zeros(ny * nz + 1, dtype=np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            start = np.cumsum(count)
            items = np.empty(start[-1], dtype=np.int64)
            fill = start[:-1].copy()
        for k in range(tris.shape[0]):
            t = V[tris[k]]
            y0, y1 = int((t[:, 1].min() - ymin) / cell), int((t[:, 1].max() - ymin) / cell)
            z0, z1 = int((t[:, 2].min() - zmin) / cell), int((t[:, 2].max() - zmin) / cell)
            for iy in range(y0, y1 + 1):
                for iz in range(z0, z1 + 1):
                    if pass_ == 0:
                        count[iy * nz + iz + 1] += 1
                    else:
                        items[fill[iy * nz + iz]] = k
                        fill[iy * nz + iz] += 1
    inside = np.zeros(points.shape[0], dtype=np.bool_)
    for i in range(points.shape[0]):
        p = points[i]
        iy, iz = int((p[1] - ymin) / cell), int((p[2] - zmin) / cell)
        if iy < 0 or iz < 0 or iy >= ny or iz >= nz:
            continue
        h = iy * nz + iz
        crossings = 0
        for j in range(start[h], start[h + 1]):
            t = V[tris[items[j]]]
            # barycentric weights of (p.y, p.z) in the projected triangle
            d = (t[1, 1] - t[0, 1]) * (t[2, 2] - t[0, 2]) - (t[2, 1] - t[0, 1]) * (t[1, 2] - t[0, 2])
            if d == 0.0:
                continue
            u = ((p[1] - t[0, 1]) * (t[2, 2] - t[0, 2]) - (t[2, 1] - t[0, 1]) * (p[2] - t[0, 2])) / d
            w = ((t[1, 1] - t[0, 1]) * (p[2] - t[0, 2]) - (p[1] - t[0, 1]) * (t[1, 2] - t[0, 2])) / d
            if u < 0.0 or w < 0.0 or u + w > 1.0:
                continue
            if t[0, 0] + u * (t[1, 0] - t[0, 0]) + w * (t[2, 0] - t[0, 0]) > p[0]:
                crossings += 1
        inside[i] = crossings % 2 == 1
    return inside


# a fixed generic rotation so that rays seldom graze edges or vertices of axis-aligned meshes
_TILT = np.linalg.qr(np.random.default_rng(12345).normal(size=(3, 3)))[0]


def inside_mask(points: np.ndarray, body_vertices: np.ndarray, body_faces: np.ndarray) -> np.ndarray:
    """Which points lie inside the closed body (ray-crossing parity, the winding number of a
    closed mesh); points outside its bounding box are outside."""
    p = np.ascontiguousarray(points, dtype=float)
    inside = np.zeros(len(p), dtype=bool)
    lo, hi = body_vertices.min(axis=0), body_vertices.max(axis=0)
    box = np.all((p >= lo) & (p <= hi), axis=1)
    if not box.any():
        return inside
    v = np.ascontiguousarray(body_vertices @ _TILT, dtype=float)
    tris = np.ascontiguousarray(body_faces, dtype=np.int64)
    edge = np.linalg.norm(v[tris[:, 1]] - v[tris[:, 0]], axis=1).mean()
    inside[box] = _crossing_parity(np.ascontiguousarray(p[box] @ _TILT), v, tris, 2.0 * edge)
    return inside


def count_inside(points: np.ndarray, body_vertices: np.ndarray, body_faces: np.ndarray) -> int:
    """How many points lie inside the closed body (`inside_mask`)."""
    return int(inside_mask(points, body_vertices, body_faces).sum())


@njit(cache=True)
def _intersecting(first, second, x, tris, neighbours):
    """Mask over the candidate pairs (i < j) whose triangles cross: an edge of one pierces the
    other. Pairs sharing a vertex are left out, or with `neighbours` those sharing one are tested
    by the edges away from it (two triangles sharing an edge meet only along it)."""
    hit = np.zeros(first.shape[0], dtype=np.bool_)
    for p in range(first.shape[0]):
        i, j = first[p], second[p]
        if i >= j:
            continue
        ti, tj = tris[i], tris[j]
        shared, common = 0, -1
        for a in range(3):
            for b in range(3):
                if ti[a] == tj[b]:
                    shared += 1
                    common = ti[a]
        if shared > 1 or (shared == 1 and not neighbours):
            continue
        for s, t in ((ti, tj), (tj, ti)):
            for e in range(3):
                u, w = s[e], s[(e + 1) % 3]
                if u == common or w == common:
                    continue
                if segment_hits_triangle(x[u], x[w], x[t[0]], x[t[1]], x[t[2]]):
                    hit[p] = True
    return hit


def intersecting_triangle_pairs(x: np.ndarray, triangles: np.ndarray, neighbours: bool = False) -> np.ndarray:
    """Pairs (k, 2) of triangles whose surfaces cross (an edge of one pierces the other), each once
    with the lower index first: pairs sharing no vertex, and with `neighbours` also those sharing
    one (an edge away from the shared vertex through the other triangle)."""
    x = np.ascontiguousarray(x, dtype=float)
    tris = np.ascontiguousarray(triangles, dtype=np.int64)
    lo, hi = triangle_boxes(x, tris)
    first, second = SpatialHash(lo, hi).pairs(lo, hi)
    hit = _intersecting(first, second, x, tris, neighbours)
    return np.column_stack([first[hit], second[hit]])


def count_intersecting_triangle_pairs(x: np.ndarray, triangles: np.ndarray) -> int:
    """Number of intersecting_triangle_pairs."""
    return len(intersecting_triangle_pairs(x, triangles))


@njit(cache=True)
def edge_crossing_mask(first, second, xe, edges, xt, tris, skip_shared):
    """Mask over candidate (edge, triangle) pairs whose segment crosses the triangle; with
    skip_shared (one mesh), pairs where the edge shares a vertex with the triangle are not tested."""
    hit = np.zeros(first.shape[0], dtype=np.bool_)
    for p in range(first.shape[0]):
        e, t = edges[first[p]], tris[second[p]]
        if skip_shared and (e[0] == t[0] or e[0] == t[1] or e[0] == t[2] or e[1] == t[0] or e[1] == t[1]
                            or e[1] == t[2]):
            continue
        hit[p] = segment_hits_triangle(xe[e[0]], xe[e[1]], xt[t[0]], xt[t[1]], xt[t[2]])
    return hit


def edge_triangle_crossings(xe: np.ndarray, edges: np.ndarray, xt: np.ndarray, triangles: np.ndarray,
                            same_mesh: bool = False) -> np.ndarray:
    """(edge, triangle) index pairs (k, 2) where an edge of one mesh pierces a triangle of another
    (or, same_mesh, of the same mesh: neighbours count, only a shared vertex is not a crossing)."""
    xe = np.ascontiguousarray(xe, dtype=float)
    xt = np.ascontiguousarray(xt, dtype=float)
    edges = np.ascontiguousarray(edges, dtype=np.int64)
    tris = np.ascontiguousarray(triangles, dtype=np.int64)
    if not len(edges) or not len(tris):
        return np.zeros((0, 2), dtype=np.int64)
    tlo, thi = triangle_boxes(xt, tris)
    ends = xe[edges]
    first, second = SpatialHash(tlo, thi).pairs(ends.min(axis=1), ends.max(axis=1))
    hit = edge_crossing_mask(first, second, xe, edges, xt, tris, same_mesh)
    return np.column_stack([first[hit], second[hit]])


def mesh_edges(triangles: np.ndarray) -> np.ndarray:
    """The unique edges (e, 2) of a triangle mesh, lower index first."""
    tris = np.asarray(triangles, dtype=np.int64)
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def crossing_counts(x: np.ndarray, triangles: np.ndarray, body_vertices: np.ndarray,
                    body_faces: np.ndarray, inside: bool = True) -> dict[str, int]:
    """What a user sees of a dressed state: cloth edges through body triangles, body edges through
    cloth triangles, cloth edges through cloth triangles (neighbours included), and with `inside`
    cloth vertices inside the body."""
    cloth_edges, body_edges = mesh_edges(triangles), mesh_edges(body_faces)
    return {
        "cloth_edges_crossing_body": len(edge_triangle_crossings(x, cloth_edges, body_vertices, body_faces)),
        "body_edges_crossing_cloth": len(edge_triangle_crossings(body_vertices, body_edges, x, triangles)),
        "cloth_edges_crossing_cloth": len(edge_triangle_crossings(x, cloth_edges, x, triangles, True)),
        **({"cloth_vertices_inside_body": count_inside(x, body_vertices, body_faces)} if inside else {}),
    }
