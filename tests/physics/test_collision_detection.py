"""Broad phase, narrow phase, CCD and the final-state checks against brute force and geometry."""

from __future__ import annotations

import numpy as np
import trimesh
from numba import njit

from efabric.physics.collision.body_kernels import nearest_surface, swept_contact
from efabric.physics.collision.checks import (
    count_inside,
    count_intersecting_triangle_pairs,
    intersecting_triangle_pairs,
)
from efabric.physics.collision.geometry import closest_on_triangle, mesh_normals
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes
from efabric.physics.grid import rectangle_mesh

RNG = np.random.default_rng(7)


def sphere(radius=0.2, subdivisions=3):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.array(s.vertices), np.array(s.faces, dtype=np.int64)


def test_spatial_hash_pairs_equal_brute_force():
    lo = RNG.uniform(-1, 1, (300, 3))
    hi = lo + RNG.uniform(0, 0.2, (300, 3))
    qlo = RNG.uniform(-1, 1, (200, 3))
    qhi = qlo + RNG.uniform(0, 0.3, (200, 3))
    first, second = SpatialHash(lo, hi, cell=0.17).pairs(qlo, qhi)
    got = set(zip(first.tolist(), second.tolist(), strict=True))
    overlap = np.all((lo[None] <= qhi[:, None]) & (hi[None] >= qlo[:, None]), axis=2)
    want = set(zip(*np.nonzero(overlap), strict=True))
    assert got == {(int(a), int(b)) for a, b in want}
    assert len(first) == len(got)  # each pair once


def test_closest_point_matches_dense_sampling():
    for _ in range(50):
        a, b, c = RNG.normal(size=(3, 3))
        p = RNG.normal(size=3) * 2
        w = closest_on_triangle(p, a, b, c)
        q = w[0] * a + w[1] * b + w[2] * c
        s, t = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
        keep = s + t <= 1
        samples = a + s[keep, None] * (b - a) + t[keep, None] * (c - a)
        assert np.linalg.norm(p - q) <= np.linalg.norm(samples - p, axis=1).min() + 1e-12
        assert np.linalg.norm(p - q) >= np.linalg.norm(samples - p, axis=1).min() - 0.02


def test_signed_distance_to_sphere_mesh():
    v, f = sphere()
    pts = RNG.normal(size=(400, 3))
    pts = pts / np.linalg.norm(pts, axis=1, keepdims=True) * RNG.uniform(0.17, 0.23, (400, 1))
    face, edge, vert = mesh_normals(v, f)
    h = SpatialHash(*triangle_boxes(v, f, 0.05))
    tri, dist, bary, normal = nearest_surface(pts, np.ones(400, bool), v, f, face, edge, vert,
                                              h.lo, h.hi, h.cell, h.start, h.items, 0.05)
    r = np.linalg.norm(pts, axis=1)
    # the mesh is inscribed: its distance lies within the chord sag of the analytic sphere's
    assert np.all(tri >= 0)
    far = np.abs(r - 0.2) > 3e-3
    assert np.all(np.sign(dist[far]) == np.sign(r[far] - 0.2))
    assert np.allclose(dist, r - 0.2, atol=3e-3)
    radial = pts / r[:, None]
    assert np.all(np.einsum("ij,ij->i", normal, radial) > 0.9)
    brute = np.array([min(np.linalg.norm(p - sum(w * v[t] for w, t in zip(closest_on_triangle(p, *v[t3]), t3,
                                                                             strict=True)))
                          for t3 in f) for p in pts[:40]])
    assert np.allclose(np.abs(dist[:40]), brute, atol=1e-12)


def test_ccd_catches_a_fast_vertex_crossing_a_triangle():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2]])
    h = SpatialHash(*triangle_boxes(v, f, 1e-3))
    x0 = np.array([[0.2, 0.2, 0.5], [0.2, 0.2, -0.5], [0.8, 0.8, 0.5]])
    x1 = np.array([[0.2, 0.2, -0.5], [0.2, 0.2, 0.5], [0.8, 0.8, -0.5]])
    t, tri, bary = swept_contact(x0, x1, np.ones(3, bool), v, v, f, h.lo, h.hi, h.cell, h.start,
                                 h.items, 1e-7)
    assert abs(t[0] - 0.5) < 1e-9 and tri[0] == 0
    assert np.allclose(bary[0], [0.6, 0.2, 0.2])
    assert tri[1] == -1  # leaving through the back is not a collision
    assert tri[2] == -1  # passes beside the triangle


def test_ccd_with_a_moving_triangle():
    v0 = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    v1 = v0 + [0, 0, 1.0]  # the triangle sweeps up through a resting point
    f = np.array([[0, 1, 2]])
    h = SpatialHash(*triangle_boxes(v0, f, 1e-3, v1))
    x = np.array([[0.25, 0.25, 0.3]])
    t, tri, _ = swept_contact(x, x, np.ones(1, bool), v0, v1, f, h.lo, h.hi, h.cell, h.start, h.items, 1e-7)
    assert tri[0] == 0 and abs(t[0] - 0.3) < 1e-9  # the front face (+z) reaches the point
    t, tri, _ = swept_contact(x, x, np.ones(1, bool), v1, v0, f, h.lo, h.hi, h.cell, h.start, h.items, 1e-7)
    assert tri[0] == -1  # coming down, the point meets the back of the face: not a contact


@njit(cache=True)
def winding_numbers(points, V, tris):
    """Generalised winding number of a closed mesh at each point (1 inside, 0 outside).

    Sum of signed solid angles, Van Oosterom & Strackee (1983), divided by 4 pi.
    """
    out = np.zeros(points.shape[0])
    for i in range(points.shape[0]):
        total = 0.0
        for k in range(tris.shape[0]):
            a = V[tris[k, 0]] - points[i]
            b = V[tris[k, 1]] - points[i]
            c = V[tris[k, 2]] - points[i]
            la, lb, lc = np.sqrt(a @ a), np.sqrt(b @ b), np.sqrt(c @ c)
            num = a @ np.cross(b, c)
            den = la * lb * lc + (a @ b) * lc + (b @ c) * la + (c @ a) * lb
            total += 2.0 * np.arctan2(num, den)
        out[i] = total / (4.0 * np.pi)
    return out


def test_count_inside_matches_the_winding_number_on_the_avatar():
    from efabric.avatar.parametric import default_avatar

    a = default_avatar()
    pts = RNG.uniform(a.vertices.min(axis=0), a.vertices.max(axis=0), (300, 3))
    reference = winding_numbers(pts, a.vertices, a.faces) > 0.5
    assert 0 < reference.sum() < len(pts)
    assert count_inside(pts, a.vertices, a.faces) == int(reference.sum())


def test_count_inside_sphere():
    v, f = sphere()
    pts = RNG.uniform(-0.3, 0.3, (2000, 3))
    r = np.linalg.norm(pts, axis=1)
    clear = np.abs(r - 0.2) > 3e-3
    assert count_inside(pts[clear], v, f) == int(np.sum(r[clear] < 0.2))


def test_intersecting_triangle_pairs():
    p2, tris = rectangle_mesh(1.0, 1.0, 8, 8)
    flat = np.column_stack([p2, np.zeros(len(p2))])
    assert count_intersecting_triangle_pairs(flat, tris) == 0
    theta = 2 * np.pi * p2[:, 0] * 8 / 9  # a curved open tube: edges lie in neighbours' planes
    tube = np.column_stack([0.15 * np.cos(theta), 0.12 * np.sin(theta), p2[:, 1]])
    assert count_intersecting_triangle_pairs(tube, tris) == 0
    crossed = np.column_stack([p2[:, 0], np.full(len(p2), 0.5), p2[:, 1] - 0.5])
    both = np.concatenate([flat, crossed])
    pairs = count_intersecting_triangle_pairs(both, np.concatenate([tris, tris + len(p2)]))
    # a vertical sheet through the middle row of a flat one: every pair along the line crosses
    assert pairs > 0
    from efabric.physics.collision.checks import _intersecting

    m = 2 * len(tris)
    i, j = np.triu_indices(m, 1)
    brute = _intersecting(i, j, both, np.concatenate([tris, tris + len(p2)]), False)
    assert pairs == brute.sum()
    # the pairs themselves: each joins a triangle of the flat sheet with one of the crossing sheet
    found = intersecting_triangle_pairs(both, np.concatenate([tris, tris + len(p2)]))
    assert np.array_equal(np.sort(found[:, 0]), np.sort(i[brute]))
    assert np.all((found[:, 0] < len(tris)) & (found[:, 1] >= len(tris)))
    # neighbours: a flat or curved sheet's triangles sharing a vertex do not cross...
    assert len(intersecting_triangle_pairs(flat, tris, neighbours=True)) == 0
    assert len(intersecting_triangle_pairs(tube, tris, neighbours=True)) == 0
    # ...but a triangle folded through one it shares a vertex with does, and only with neighbours
    fan = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, 0.3, -0.5], [0.3, 0.3, 0.5]])
    two = np.array([[0, 1, 2], [0, 3, 4]])
    assert len(intersecting_triangle_pairs(fan, two)) == 0
    assert intersecting_triangle_pairs(fan, two, neighbours=True).tolist() == [[0, 1]]


def test_coplanar_times_find_every_front_to_back_crossing():
    from efabric.physics.collision.geometry import coplanar_times

    out = np.empty(3)
    t = np.linspace(0.0, 1.0, 20001)
    for _ in range(300):
        p0, p1, a0, a1, b0, b1, c0, c1 = RNG.normal(size=(8, 3))
        found = coplanar_times(p0, p1, a0, a1, b0, b1, c0, c1, out)
        ends = ((p0, p1), (a0, a1), (b0, b1), (c0, c1))
        p, a, b, c = (u0[None] + t[:, None] * (u1 - u0)[None] for u0, u1 in ends)
        f = np.einsum("ij,ij->i", np.cross(b - a, c - a), p - a)
        entries = t[1:][(f[:-1] > 0) & (f[1:] <= 0)]
        assert found == len(entries)
        assert np.allclose(out[:found], entries, atol=1e-4)


def test_may_become_coplanar_rejects_only_pairs_that_never_meet_the_plane():
    from efabric.physics.collision.geometry import coplanar_times, may_become_coplanar

    out = np.empty(3)
    t = np.linspace(0.0, 1.0, 4001)
    rejected = 0
    for k in range(600):
        # points near one plane and moving little, as in a step, and now and then a grazing case
        x0 = RNG.normal(size=(4, 3)) * [1.0, 1.0, 0.05]
        x1 = x0 + RNG.normal(scale=0.05 if k % 3 else 0.005, size=(4, 3))
        ends = [(x0[j], x1[j]) for j in range(4)]
        p, a, b, c = (u0[None] + t[:, None] * (u1 - u0)[None] for u0, u1 in ends)
        f = np.einsum("ij,ij->i", np.cross(b - a, c - a), p - a)
        may = may_become_coplanar(x0, x1, 0, x0, x1, 1, x0, x1, 2, x0, x1, 3)
        if np.any(np.sign(f[:-1]) != np.sign(f[1:])):
            assert may  # a sign change of the triple product is never rejected
        if not may:
            rejected += 1
            front = coplanar_times(x0[0], x1[0], x0[1], x1[1], x0[2], x1[2], x0[3], x1[3], out)
            back = coplanar_times(x0[0], x1[0], x0[1], x1[1], x0[3], x1[3], x0[2], x1[2], out)
            assert front == back == 0 and (np.all(f > 0) or np.all(f < 0))
    assert rejected > 300  # and it is a filter: most such pairs never reach the plane


def crumpled_sheet(cells=9):
    """A sheet folded over itself with random motions: many overlapping boxes far apart on the mesh."""
    p2, tris = rectangle_mesh(1.0, 1.0, cells, cells)
    x0 = np.column_stack([np.cos(3 * p2[:, 0]), np.sin(3 * p2[:, 0]), p2[:, 1]]) * [0.2, 0.2, 1.0]
    x0 += RNG.normal(scale=0.02, size=x0.shape)
    return x0, x0 + RNG.normal(scale=0.03, size=x0.shape), tris


def test_tree_overlaps_equal_brute_force():
    from efabric.physics.collision.bvh import TriangleTree

    x, moved, tris = crumpled_sheet()
    tree = TriangleTree(x, tris)  # laid out at x, queried with the boxes of another shape
    lo, hi = triangle_boxes(moved, tris, 0.01)
    t1, t2 = tree.overlapping_pairs(lo, hi)
    got = {(min(a, b), max(a, b)) for a, b in zip(t1.tolist(), t2.tolist(), strict=True)}
    overlap = np.all((lo[:, None] <= hi[None]) & (hi[:, None] >= lo[None]), axis=2)
    i, j = np.nonzero(np.triu(overlap, 1))
    assert got == set(zip(i.tolist(), j.tolist(), strict=True))
    assert len(t1) == len(got)  # each pair once


def test_swept_candidates_equal_brute_force_and_know_when_they_cover():
    from efabric.physics.collision.candidates import SelfBroadPhase
    from efabric.physics.model import mesh_topology

    x0, x1, tris = crumpled_sheet()
    edges, edge_tris = mesh_topology(tris)[:2]
    pad = 0.01
    c = SelfBroadPhase(len(x0), tris, edges, edge_tris[:, 0]).sweep(x0, x1, pad)
    lo, hi = np.minimum(x0, x1) - pad, np.maximum(x0, x1) + pad
    tlo, thi = lo[tris].min(axis=1), hi[tris].max(axis=1)
    box = np.all((lo[:, None] <= thi[None]) & (hi[:, None] >= tlo[None]), axis=2)
    box &= ~np.any(tris[None] == np.arange(len(x0))[:, None, None], axis=2)  # not a corner
    want = set(zip(*(a.tolist() for a in np.nonzero(box)), strict=True))
    got = list(zip(c.vt_vertex.tolist(), c.vt_triangle.tolist(), strict=True))
    assert set(got) == want and len(got) == len(want) and got == sorted(got)
    elo, ehi = lo[edges].min(axis=1), hi[edges].max(axis=1)
    box = np.all((elo[:, None] <= ehi[None]) & (ehi[:, None] >= elo[None]), axis=2)
    shared = np.any(edges[:, None, :, None] == edges[None, :, None, :], axis=(2, 3))
    want = set(zip(*(a.tolist() for a in np.nonzero(np.triu(box & ~shared, 1))), strict=True))
    got = list(zip(c.ee_first.tolist(), c.ee_second.tolist(), strict=True))
    assert set(got) == want and len(got) == len(want) and got == sorted(got)
    # a motion inside the boxes with room for the reach is covered; one vertex beyond is not
    assert c.covers(x0, x1, pad) and c.covers(x1, x1, 0.5 * pad)
    beyond = x1.copy()
    beyond[7, 2] = hi[7, 2] + 1e-4
    assert not c.covers(x0, beyond, 0.0)


def _brute_crossings(xe, edges, xt, tris, skip_shared):
    from efabric.physics.collision.geometry import segment_hits_triangle

    return sorted((i, k) for i, e in enumerate(edges) for k, t in enumerate(tris)
                  if not (skip_shared and set(e) & set(t))
                  and segment_hits_triangle(xe[e[0]], xe[e[1]], xt[t[0]], xt[t[1]], xt[t[2]]))


def test_crossing_counts_see_a_sheet_through_a_box_both_ways():
    from efabric.physics.collision.checks import crossing_counts, edge_triangle_crossings, mesh_edges

    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    bv, bf = np.array(box.vertices), np.array(box.faces)
    v2, tris = rectangle_mesh(0.5, 0.5, 6, 6)
    flat = np.column_stack([v2 - 0.25, np.zeros(len(v2))])  # a sheet through the middle of the box
    counts = crossing_counts(flat, tris, bv, bf)
    assert counts["cloth_edges_crossing_body"] > 0 and counts["body_edges_crossing_cloth"] > 0
    # the box's vertical edges pierce the sheet: 4 edges, as a brute-force count says
    edges = mesh_edges(bf)
    brute = _brute_crossings(bv, edges, flat, tris, False)
    assert len(edge_triangle_crossings(bv, edges, flat, tris)) == len(brute) >= 4
    above = flat + [0.0, 0.0, 0.15]
    assert set(crossing_counts(above, tris, bv, bf).values()) == {0}


def test_self_crossings_count_neighbours_but_not_a_shared_vertex():
    from efabric.physics.collision.checks import (
        edge_triangle_crossings,
        intersecting_triangle_pairs,
        mesh_edges,
    )

    # two triangles sharing vertex 0, the second folded through the first: neighbours that cross
    x = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 0.2, -0.5], [0.2, 0.5, 0.5]], float)
    tris = np.array([[0, 1, 2], [0, 3, 4]])
    edges = mesh_edges(tris)
    found = edge_triangle_crossings(x, edges, x, tris, same_mesh=True)
    assert len(found) == len(_brute_crossings(x, edges, x, tris, True)) == 1
    assert len(intersecting_triangle_pairs(x, tris)) == 0  # the older count skips such neighbours
    flat = x.copy()
    flat[3:, 2] = 0.0
    flat[3] = [-0.5, -0.2, 0.0]
    flat[4] = [-0.2, -0.5, 0.0]
    assert len(edge_triangle_crossings(flat, edges, flat, tris, same_mesh=True)) == 0
