"""Cloth against a rigid or moving body: the paper's inelastic sliding response (3.2.1, 3.2.2),
made robust with a thickness band, continuous collision detection and Coulomb friction.
"""

from __future__ import annotations

import copy

import numpy as np

from efabric.physics.collision.body_kernels import nearest_surface, swept_contact
from efabric.physics.collision.checks import inside_mask
from efabric.physics.collision.geometry import edge_index, mesh_normals
from efabric.physics.collision.spatial_hash import SpatialHash, triangle_boxes
from efabric.physics.constraints import VertexConstraints

CONTACT_BAND = 1.5  # contacts are kept up to this many thicknesses (hysteresis against chatter)
RESTING = 1e-9  # normal relative speed, as a fraction of the speeds, that is resting contact


def tangential_keep_magnitude(vectors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """The paper's seam-particle response (3.2.2): |F| unit(F - (F.N) N), row by row."""
    t = vectors - np.einsum("ij,ij->i", vectors, normals)[:, None] * normals
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    mag = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.where(norm > 1e-12, t * (mag / np.maximum(norm, 1e-300)), 0.0)


class BodyCollider:
    """CollisionHandler for cloth against a closed body mesh (vertices (k, 3) m, outward faces).

    thickness: the cloth keeps this distance from the surface, m. friction: Coulomb coefficient;
    the normal load is the impulse that stops the approach plus the gravity component pressing
    on the surface (tension pressing cloth onto curved skin is not counted).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, thickness: float = 4e-3,
                 friction: float = 0.3, *, fixed: np.ndarray | None = None,
                 gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)):
        self.tris = np.ascontiguousarray(faces, dtype=np.int64)
        self._edges = edge_index(self.tris)
        self.thickness = float(thickness)
        self.friction = float(friction)
        self.gravity = np.asarray(gravity, dtype=float)
        self._next: np.ndarray | None = None
        self._set_body(np.asarray(vertices, dtype=float))
        self._set_cloth(fixed)

    def for_cloth(self, fixed: np.ndarray | None = None) -> BodyCollider:
        """A collider for another cloth (a model rebuilt after a merge) sharing this one's body
        (its normals and hash), with no seam, belt or stuck vertices yet."""
        new = copy.copy(self)
        new._set_cloth(fixed)
        return new

    def _set_cloth(self, fixed: np.ndarray | None) -> None:
        self._fixed = None if fixed is None else np.asarray(fixed, dtype=bool)
        self._size = 0
        self.seam = np.zeros(0, dtype=bool)
        self.sticky = np.zeros(0, dtype=bool)
        self.stuck_tri = np.zeros(0, dtype=np.int64)
        self.stuck_bary = np.zeros((0, 3))
        self._began_inside = np.zeros(0, dtype=np.int64)
        self.__dict__.pop("_locked", None)  # the last step's, over the other cloth's vertices
        self.stats = {"ccd_hits": 0, "pushed_out": 0, "contacts": 0}

    # -- configuration -------------------------------------------------------------------------
    def move_to(self, vertices: np.ndarray) -> None:
        """Body positions at the end of the next step (a moving collider); velocities follow."""
        self._next = np.asarray(vertices, dtype=float)
        self._hash = self._build_hash(self.vertices, self._next)

    def mark_seam(self, vertices: np.ndarray) -> None:
        """Seam particles: their sliding keeps the velocity's magnitude (paper 3.2.2)."""
        self._ensure(int(np.max(vertices)) + 1)
        self.seam[vertices] = True

    def clear_seam(self, vertices: np.ndarray | None = None) -> None:
        """Stop treating `vertices` (all if None) as seam particles, e.g. once their seam closed."""
        self.seam[slice(None) if vertices is None else vertices] = False

    def mark_sticky(self, vertices: np.ndarray) -> None:
        """Belt or sleeve points: once they touch the body they stay on it with zero velocity."""
        self._ensure(int(np.max(vertices)) + 1)
        self.sticky[vertices] = True

    def renumber_stuck(self, previous: BodyCollider, survivor: np.ndarray) -> None:
        """Keep the belt points that `previous` had stuck, after cloth vertex i became survivor[i]."""
        self._ensure(int(np.max(survivor)) + 1)
        was = np.flatnonzero(previous.stuck_tri[: len(survivor)] >= 0)
        self.stuck_tri[survivor[was]] = previous.stuck_tri[was]
        self.stuck_bary[survivor[was]] = previous.stuck_bary[was]

    # -- CollisionHandler ----------------------------------------------------------------------
    def begin_step(self, x: np.ndarray, v: np.ndarray, dt: float, constraints: VertexConstraints) -> None:
        """Slide constraints (normal velocity change removed) on vertices resting on or approaching
        the body; stuck belt points are fixed to the body's motion."""
        self._ensure(len(x))
        self._locked = np.all(constraints.projection == 0.0, axis=(1, 2))
        if self._fixed is not None:
            self._locked |= self._fixed
        active = ~self._locked
        tri, dist, bary, normal = self._nearest(x, active, self.vertices, self._normals,
                                                CONTACT_BAND * self.thickness)
        contact = tri >= 0
        self._began_inside = np.flatnonzero(contact & (dist < 0.0))
        vb = self._body_velocity(tri, bary, dt)
        self._stick(contact & self.sticky & (self.stuck_tri < 0), tri, bary)
        stuck = np.flatnonzero((self.stuck_tri >= 0) & active)
        if len(stuck):
            vs = self._body_velocity(self.stuck_tri[stuck], self.stuck_bary[stuck], dt)
            constraints.fix(stuck, vs - v[stuck])
        vn = np.einsum("ij,ij->i", v - vb, normal)
        # resting on a moving body: the last step's response removed the approach, leaving vn = 0
        # but for round-off, whose sign comes from the linear solver's last bits; the body pushes
        # on, so such a contact is held like an approaching one. On a still body nothing presses a
        # resting contact but gravity (below), and cloth free to leave it is not held.
        speed_b = np.linalg.norm(vb, axis=1)
        resting = (vn < 0.0) | ((speed_b > 0.0) & (vn <= RESTING * (np.linalg.norm(v, axis=1) + speed_b)))
        pressing = resting | ((vn <= 1e-3) & (normal @ self.gravity < 0.0))
        slide = np.flatnonzero(contact & active & (self.stuck_tri < 0) & pressing)
        if len(slide):
            constraints.slide(slide, normal[slide])
            constraints.prescribed_dv[slide] -= np.minimum(vn[slide], 0.0)[:, None] * normal[slide]
        self.stats["contacts"] = int(contact.sum())

    def end_step(self, x_start: np.ndarray, x_end: np.ndarray, v_end: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray]:
        """CCD over the step, push-out to the thickness, inelastic normal velocity, friction."""
        self._ensure(len(x_end))
        x, v = np.array(x_end, dtype=float), np.array(v_end, dtype=float)
        body_end = self.vertices if self._next is None else self._next
        normals_end = self._normals if self._next is None else mesh_normals(body_end, self.tris, self._edges)
        locked = getattr(self, "_locked", np.zeros(len(x), dtype=bool))
        if len(locked) != len(x):
            locked = np.zeros(len(x), dtype=bool)
        if self._fixed is not None:
            locked = locked | self._fixed
        free = ~locked & (self.stuck_tri < 0)
        h = self._hash
        hit_t, tri, bary = swept_contact(np.ascontiguousarray(x_start, dtype=float), x, free,
                                         self.vertices, body_end, self.tris, h.lo, h.hi, h.cell,
                                         h.start, h.items, 1e-7)
        hit = np.flatnonzero(tri >= 0)
        if len(hit):
            n = normals_end[0][tri[hit]]
            x[hit] = np.einsum("ij,ijk->ik", bary[hit], body_end[self.tris[tri[hit]]]) + self.thickness * n
            v[hit] = self._respond(v[hit], self._body_velocity(tri[hit], bary[hit], dt), n, hit, dt)
        tri, dist, bary, normal = self._nearest(x, free, body_end, normals_end,
                                                1.25 * self.thickness)
        # points that began the step inside and went deeper: searched wide, so they come out
        deep = self._began_inside[(tri[self._began_inside] < 0) & free[self._began_inside]]
        if len(deep):
            found = self._nearest(x[deep], np.ones(len(deep), dtype=bool), body_end, normals_end, 0.1)
            for full, part in zip((tri, dist, bary, normal), found, strict=True):
                full[deep] = part
            tri[deep[dist[deep] >= 0.0]] = -1  # found outside beyond the band: no contact
        touch = np.flatnonzero(tri >= 0)
        inside = touch[dist[touch] < self.thickness]
        x[inside] += (self.thickness - dist[inside])[:, None] * normal[inside]
        soft = np.setdiff1d(touch, hit)
        vb = self._body_velocity(tri[soft], bary[soft], dt)
        v[soft] = self._respond(v[soft], vb, normal[soft], soft, dt)
        self._stick(np.isin(np.arange(len(x)), touch) & self.sticky & (self.stuck_tri < 0), tri, bary)
        stuck = np.flatnonzero((self.stuck_tri >= 0) & ~locked)
        if len(stuck):
            corners = body_end[self.tris[self.stuck_tri[stuck]]]
            x[stuck] = (np.einsum("ij,ijk->ik", self.stuck_bary[stuck], corners)
                        + self.thickness * normals_end[0][self.stuck_tri[stuck]])
            v[stuck] = self._body_velocity(self.stuck_tri[stuck], self.stuck_bary[stuck], dt)
        self.stats["ccd_hits"] += len(hit)
        self.stats["pushed_out"] += len(inside)
        if self._next is not None:
            self._set_body(self._next)
            self._next = None
        return x, v

    # -- queries used by checks and tests ------------------------------------------------------
    def signed_distance(self, points: np.ndarray, radius: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance to the body (negative inside; +inf beyond `radius`) and outward normals."""
        p = np.ascontiguousarray(points, dtype=float)
        hsh = SpatialHash(*triangle_boxes(self.vertices, self.tris, radius))
        face, edge, vert = self._normals
        _, dist, _, normal = nearest_surface(p, np.ones(len(p), dtype=np.bool_), self.vertices, self.tris,
                                             face, edge, vert, hsh.lo, hsh.hi, hsh.cell, hsh.start,
                                             hsh.items, radius)
        return dist, normal

    def project_out(self, points: np.ndarray, radius: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
        """Points inside the body (to `radius` m deep) or closer to it than the thickness moved
        along the outward normal to the thickness; returns (points, moved mask). Inside is told by
        the crossing parity, so only those points pay for the wide nearest-surface search."""
        p = np.array(points, dtype=float)
        dist, normal = self.signed_distance(p, CONTACT_BAND * self.thickness)
        deep = np.flatnonzero(inside_mask(p, self.vertices, self.tris) & ~np.isfinite(dist))
        if len(deep):
            dist[deep], normal[deep] = self.signed_distance(p[deep], radius)
        moved = np.isfinite(dist) & (dist < self.thickness)
        p[moved] += (self.thickness - dist[moved])[:, None] * normal[moved]
        return p, moved

    # -- internals -----------------------------------------------------------------------------
    def _set_body(self, vertices: np.ndarray) -> None:
        self.vertices = np.ascontiguousarray(vertices, dtype=float)
        self._normals = mesh_normals(self.vertices, self.tris, self._edges)
        self._hash = self._build_hash(self.vertices, None)

    def _build_hash(self, start: np.ndarray, end: np.ndarray | None) -> SpatialHash:
        return SpatialHash(*triangle_boxes(start, self.tris, CONTACT_BAND * self.thickness, end))

    def _ensure(self, n: int) -> None:
        if n <= self._size:
            return
        grow = n - self._size
        self.seam = np.concatenate([self.seam, np.zeros(grow, bool)])
        self.sticky = np.concatenate([self.sticky, np.zeros(grow, bool)])
        self.stuck_tri = np.concatenate([self.stuck_tri, np.full(grow, -1, np.int64)])
        self.stuck_bary = np.concatenate([self.stuck_bary, np.zeros((grow, 3))])
        self._size = n

    def _nearest(self, x, active, body, normals, radius):
        h = self._hash
        face, edge, vert = normals
        return nearest_surface(np.ascontiguousarray(x, dtype=float), active, body, self.tris, face, edge,
                               vert, h.lo, h.hi, h.cell, h.start, h.items, radius)

    def _body_velocity(self, tri: np.ndarray, bary: np.ndarray, dt: float) -> np.ndarray:
        """Velocity of the body surface at the given points over the coming/current step, m/s."""
        if self._next is None:
            return np.zeros((len(tri), 3))
        disp = (self._next - self.vertices)[self.tris[np.maximum(tri, 0)]]
        return np.where((tri >= 0)[:, None], np.einsum("ij,ijk->ik", bary, disp) / dt, 0.0)

    def _stick(self, new: np.ndarray, tri: np.ndarray, bary: np.ndarray) -> None:
        idx = np.flatnonzero(new & (tri >= 0))
        self.stuck_tri[idx] = tri[idx]
        self.stuck_bary[idx] = bary[idx]

    def _respond(self, v: np.ndarray, vb: np.ndarray, n: np.ndarray, idx: np.ndarray,
                 dt: float) -> np.ndarray:
        """Remove the approaching normal relative velocity; Coulomb friction on the tangential part.

        Seam particles instead keep their speed, turned tangential (paper 3.2.2)."""
        vr = v - vb
        vn = np.einsum("ij,ij->i", vr, n)
        approach = np.minimum(vn, 0.0)
        vr = vr - approach[:, None] * n
        vt = vr - np.einsum("ij,ij->i", vr, n)[:, None] * n
        load = -approach + np.maximum(0.0, -(n @ self.gravity)) * dt
        speed = np.linalg.norm(vt, axis=1)
        keep = np.clip(1.0 - self.friction * load / np.maximum(speed, 1e-300), 0.0, 1.0)
        out = vr - vt * (1.0 - keep)[:, None]
        seam = self.seam[idx] & (vn < 0.0)
        if seam.any():
            out[seam] = tangential_keep_magnitude((v - vb)[seam], n[seam])
        return out + vb
