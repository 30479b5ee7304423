"""The crossing guard: the last collision handler of a step, which lets no motion make cloth cross
the (still) body or itself. Every pair whose surfaces could start crossing during the step, cloth
vertex against body triangle, cloth triangle against body vertex, cloth edge against body edge,
and cloth vertex-triangle and edge-edge pairs, is checked continuously (`ccd`); the vertices of a
pair that meets are stopped short of the meeting by scaling back their motion, and the check is
repeated on the new motion, a vertex that keeps meeting being held where it started. A state free
of crossings therefore stays free of them, whatever the forces and impulses before did (the
guarantee the barrier methods give, IPC and its successors, here as a filter on the motion).

Crossings that a step starts with (a merge's new triangles, a placement, a body that crosses
itself) cannot be kept by the motion: pairs touching their vertices are left free, so penalties
and the untangling can remove them, and a crossing can only spread one ring per step.
"""

from __future__ import annotations

import numpy as np

from efabric.physics.collision.ccd import NO_EVENT, edge_edge_times, point_triangle_times
from efabric.physics.collision.checks import edge_crossing_mask, edge_triangle_crossings, mesh_edges
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes
from efabric.physics.constraints import VertexConstraints
from efabric.physics.model import ClothModel

CCD_TOL = 1e-7  # m: two points this close at a coplanar time meet
STOP_AT = 0.9  # a pair that meets at time t of the motion is stopped at STOP_AT * t at the latest,
MIN_GAP = 1e-5  # m, and this far from the meeting: well above float32's resolution in frames
SCALE_ROUNDS = 4  # rounds of scaling back, then meeting vertices are held at the start
HOLD_ROUNDS = 32


class StillBody:
    """A body mesh (vertices (k, 3) m, faces) that does not move, hashed once for the guard's
    queries: its triangles, its vertices and its edges."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, tol: float = CCD_TOL):
        self.vertices = np.ascontiguousarray(vertices, dtype=float)
        self.tris = np.ascontiguousarray(faces, dtype=np.int64)
        self.edges = np.ascontiguousarray(mesh_edges(self.tris), dtype=np.int64)
        self.ids = np.arange(len(self.vertices))
        self.tol = float(tol)
        self.tri_hash = SpatialHash(*triangle_boxes(self.vertices, self.tris, self.tol))
        cell = self.tri_hash.cell  # points and edges in cells sized for the triangles
        self.vertex_hash = SpatialHash(self.vertices - self.tol, self.vertices + self.tol, cell)
        self.edge_hash = SpatialHash(*triangle_boxes(self.vertices, self.edges, self.tol), cell)

    def sweep(self, x0: np.ndarray, x1: np.ndarray, tris: np.ndarray, edges: np.ndarray):
        """Candidate pairs of a cloth's motion x0 -> x1 (its triangles and edges) with the body:
        the index lists (cloth vertex, body triangle), (cloth triangle, body vertex) and (cloth
        edge, body edge) whose boxes overlap (the cloth's swept, grown by tol), and each pair's
        cloth vertices (k, 4; -1 pads) in that order."""
        lo, hi = np.minimum(x0, x1) - self.tol, np.maximum(x0, x1) + self.tol
        vf = self.tri_hash.pairs(lo, hi)
        fv = self.vertex_hash.pairs(lo[tris].min(axis=1), hi[tris].max(axis=1))
        ee = self.edge_hash.pairs(lo[edges].min(axis=1), hi[edges].max(axis=1))
        members = np.concatenate([_rows([vf[0]]), _rows(list(tris[fv[0]].T)), _rows(list(edges[ee[0]].T))])
        return members, [vf, fv, ee]

    def crossing_edges(self, x: np.ndarray, edges: np.ndarray) -> np.ndarray:
        """Mask (e,) of the edges (e, 2) of points x that pierce a body triangle."""
        lo, hi = triangle_boxes(x, edges, self.tol)
        e, t = self.tri_hash.pairs(lo, hi)
        hit = edge_crossing_mask(e, t, x, edges, self.vertices, self.tris, False)
        return np.bincount(e[hit], minlength=len(edges)) > 0

    def crossed_triangles(self, x: np.ndarray, tris: np.ndarray) -> np.ndarray:
        """Mask (m,) of the triangles (m, 3) of points x that a body edge pierces."""
        lo, hi = triangle_boxes(x, tris, self.tol)
        t, e = self.edge_hash.pairs(lo, hi)
        hit = edge_crossing_mask(e, t, self.vertices, self.edges, x, tris, False)
        return np.bincount(t[hit], minlength=len(tris)) > 0


class CrossingGuard:
    """CollisionHandler for a cloth model against a still body (`StillBody`), and against itself
    when `layers` (the SelfCollider, whose broad phase and ignored vertices are shared) is given.
    Stats (into `stats` if given, so that a run's rebuilt guards add up): vertices clamped and
    held (summed over motions), unresolved meetings (the most in one motion; only a prescribed
    motion can leave one), vertices left free in the last motion for starting in a crossing, and
    motions that started with one."""

    def __init__(self, body: StillBody, model: ClothModel, layers=None, stats: dict | None = None):
        self.still = body
        self.body, self.body_tris, self.body_edges = body.vertices, body.tris, body.edges
        self.tris = np.ascontiguousarray(model.triangles, dtype=np.int64)
        self.edges = np.ascontiguousarray(model.edges, dtype=np.int64)
        self.fixed = np.asarray(model.fixed, dtype=bool)
        self.n = model.n_vertices
        self.layers = layers
        self.tol = body.tol
        self._cloth_ids = np.arange(self.n)
        self._last: np.ndarray | None = None
        self._last_taint = (np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=bool))
        self.stats = {} if stats is None else stats
        for key in ("clamped", "held", "unresolved", "left_free", "motions", "motions_starting_crossed"):
            self.stats.setdefault(key, 0)

    # -- CollisionHandler ----------------------------------------------------------------------
    def begin_step(self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints) -> None:
        """Nothing to add before the step: the guard only filters the motion."""

    def end_step(self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The motion x_start -> x_end with every meeting vertex's part scaled back (its velocity
        likewise), so that no pair starts crossing."""
        x0 = np.ascontiguousarray(x_start, dtype=float)
        x1 = np.ascontiguousarray(x_end, dtype=float)
        s = self.filter(x0, x1)
        x = x0 + s[:, None] * (x1 - x0)
        self._last = x.copy()
        return x, np.asarray(v_end, dtype=float) * s[:, None]

    def resolve_motion(self, x_start: np.ndarray, x_end: np.ndarray) -> np.ndarray:
        """Positions of a motion that is not a step (a merge, an untangling), filtered alike."""
        x0 = np.ascontiguousarray(x_start, dtype=float)
        x1 = np.ascontiguousarray(x_end, dtype=float)
        x = x0 + self.filter(x0, x1)[:, None] * (x1 - x0)
        self._last = x.copy()
        return x

    # -- the filter ----------------------------------------------------------------------------
    def filter(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """The fraction (n,) of each vertex's motion x0 -> x1 that it may make."""
        free_body, free_self = self._start_crossings(x0)
        members, kinds, cands = self._pairs(x0, x1)
        movable = ~self.fixed
        exempt = np.where(kinds == 0, _touches(free_body, members), _touches(free_self, members))
        s = np.ones(self.n)
        check = ~exempt
        clamped = np.zeros(self.n, dtype=bool)
        held = np.zeros(self.n, dtype=bool)
        hits = 0
        for round_ in range(SCALE_ROUNDS + HOLD_ROUNDS):
            x = x0 + s[:, None] * (x1 - x0)
            t, speed = self._times(x0, x, cands, check)
            hit = t < NO_EVENT
            hits = int(hit.sum())
            if not hits:
                break
            m = members[hit]
            valid = (m >= 0) & movable[np.maximum(m, 0)]
            before = s.copy()
            if round_ < SCALE_ROUNDS:
                # each meeting pair's vertices go back short of the meeting
                stop = np.minimum(STOP_AT * t[hit], t[hit] - MIN_GAP / np.maximum(speed[hit], 1e-300))
                scale = np.broadcast_to(np.maximum(stop, 0.0)[:, None], m.shape)
                np.minimum.at(s, m[valid], before[m[valid]] * scale[valid])
            else:
                s[m[valid]] = 0.0
                held[m[valid]] = True
            changed = s != before
            clamped |= changed
            if not changed.any():
                break  # only prescribed (fixed) vertices move in the pairs left
            check = ~exempt & _touches(changed, members)
        crossed = int((self._last_taint[0] | self._last_taint[1]).sum())
        st = self.stats
        st["clamped"] += int(clamped.sum())
        st["held"] += int(held.sum())
        st["unresolved"] = max(st["unresolved"], hits)
        st["left_free"] = crossed
        st["motions"] += 1
        st["motions_starting_crossed"] += int(crossed > 0)
        return s

    def _times(self, x0, x, cands, check):
        """Event times of every candidate pair over x0 -> x (NO_EVENT where not checked) and the
        approach speeds then, m per unit of the motion."""
        (vf_i, vf_t), (fv_t, fv_i), (ee_e, ee_f), (svt_i, svt_t), (see_e, see_f) = cands
        body, tol = self.body, self.tol
        ends = np.cumsum([0] + [len(c[0]) for c in cands])
        c = [np.ascontiguousarray(check[a:b]) for a, b in zip(ends[:-1], ends[1:], strict=True)]
        parts = [
            point_triangle_times(x0, x, self._cloth_ids, body, body, self.body_tris, vf_i, vf_t, c[0], tol),
            point_triangle_times(body, body, self.still.ids, x0, x, self.tris, fv_i, fv_t, c[1], tol),
            edge_edge_times(x0, x, self.edges, body, body, self.body_edges, ee_e, ee_f, c[2], tol),
            point_triangle_times(x0, x, self._cloth_ids, x0, x, self.tris, svt_i, svt_t, c[3], tol),
            edge_edge_times(x0, x, self.edges, x0, x, self.edges, see_e, see_f, c[4], tol),
        ]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def _pairs(self, x0: np.ndarray, x1: np.ndarray):
        """Candidate pairs of the motion x0 -> x1: their cloth vertices (k, 4; -1 pads), kind
        (0 body, 1 self) and the index lists per test, in the order _times reads them."""
        body_members, cands = self.still.sweep(x0, x1, self.tris, self.edges)
        blocks = [body_members]
        if self.layers is not None:
            c = self.layers.candidates(x0, x1, self.tol)
            svt = (c.vt_vertex, c.vt_triangle)
            see = (c.ee_first, c.ee_second)
            blocks += [_rows([svt[0], *self.tris[svt[1]].T]),
                       _rows([*self.edges[see[0]].T, *self.edges[see[1]].T])]
            cands += [svt, see]
        else:
            empty = np.zeros(0, dtype=np.int64)
            cands += [(empty, empty), (empty, empty)]
        kinds = np.ones(sum(len(m) for m in blocks), dtype=np.int8)
        kinds[: len(body_members)] = 0
        return np.concatenate(blocks), kinds, cands

    def _start_crossings(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (n,) of cloth elements crossing the body, and of cloth elements crossing cloth
        (or out of self-collision), at x0. After a guarded motion only elements touching the last
        such vertices can cross, so only those are tested again."""
        same = self._last is not None and self._last.shape == x0.shape and np.array_equal(self._last, x0)
        body_taint, self_taint = self._last_taint
        if same and not (body_taint.any() or self_taint.any()):
            free_body, free_self = body_taint, self_taint
        else:
            near = (body_taint | self_taint) if same else np.ones(self.n, dtype=bool)
            free_body, free_self = self._crossing_vertices(x0, near)
        self._last_taint = (free_body, free_self)
        if self.layers is not None:
            free_self = free_self | self.layers.ignored
        return free_body, free_self

    def _crossing_vertices(self, x0: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertices of crossing elements among those with a vertex in `near` (n,)."""
        e_sub = np.flatnonzero(near[self.edges].any(axis=1))
        t_sub = np.flatnonzero(near[self.tris].any(axis=1))
        edges, tris = self.edges[e_sub], self.tris[t_sub]
        body = np.zeros(self.n, dtype=bool)
        body[edges[self.still.crossing_edges(x0, edges)].ravel()] = True
        body[tris[self.still.crossed_triangles(x0, tris)].ravel()] = True
        cloth = np.zeros(self.n, dtype=bool)
        if self.layers is not None:
            # near edges through any triangle, and (unless all are near) any edge through near ones
            tests = [(edges, self.tris)] if near.all() else [(edges, self.tris), (self.edges, tris)]
            for e, t in tests:
                c = edge_triangle_crossings(x0, e, x0, t, same_mesh=True)
                cloth[e[c[:, 0]].ravel()] = True
                cloth[t[c[:, 1]].ravel()] = True
        return body, cloth


def _rows(cols: list) -> np.ndarray:
    """Index columns (each (k,)) as the rows (k, 4) of a pair's vertices, -1 padded."""
    out = np.full((len(cols[0]), 4), -1, dtype=np.int64)
    for j, c in enumerate(cols):
        out[:, j] = c
    return out


def _touches(mask: np.ndarray, members: np.ndarray) -> np.ndarray:
    """Rows of members (k, 4; -1 pads) with a vertex in mask (n,)."""
    if not mask.any():
        return np.zeros(len(members), dtype=bool)
    return (mask[np.maximum(members, 0)] & (members >= 0)).any(axis=1)
