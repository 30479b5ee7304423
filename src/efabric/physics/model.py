"""The static cloth model (rest geometry, topology, materials) and the time-varying state."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from efabric.errors import PatternError
from efabric.physics.material import Material


@dataclass(frozen=True)
class ClothModel:
    """Everything about a cloth that does not change during a simulation.

    Arrays (n vertices, m triangles, e edges, h hinges):
    - triangles (m, 3) int64, counter-clockwise in the material frame.
    - rest_tri_uv (m, 3, 2): each triangle's corners in its material frame, metres, warp = +u.
      Stored per triangle so that pieces merged at seams keep their own rest shapes.
    - tri_material (m,) int64 index into `materials`.
    - mass (n,) kg, lumped from areal density.
    - edges (e, 2) sorted vertex pairs; edge_triangles (e, 2), -1 where an edge is on a boundary.
    - hinges (h, 4): (edge v0, edge v1, opposite vertex in triangle 0, in triangle 1);
      hinge_triangles (h, 2).
    - fixed (n,) bool: vertices held in place.
    - piece (n,) int64: which piece each vertex came from; uv (n, 2) texture coordinates, m.
    """

    triangles: np.ndarray
    rest_tri_uv: np.ndarray
    tri_material: np.ndarray
    materials: tuple[Material, ...]
    mass: np.ndarray
    edges: np.ndarray
    edge_triangles: np.ndarray
    hinges: np.ndarray
    hinge_triangles: np.ndarray
    fixed: np.ndarray
    piece: np.ndarray
    uv: np.ndarray
    piece_names: tuple[str, ...] = ("cloth",)

    @property
    def n_vertices(self) -> int:
        return len(self.mass)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def rest_areas(self) -> np.ndarray:
        """Rest area of each triangle, m^2."""
        a = self.rest_tri_uv[:, 1] - self.rest_tri_uv[:, 0]
        b = self.rest_tri_uv[:, 2] - self.rest_tri_uv[:, 0]
        return 0.5 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])

    def state(self, positions: np.ndarray, velocities: np.ndarray | None = None) -> State:
        """A state of this model at time 0."""
        x = np.array(positions, dtype=float)
        if x.shape != (self.n_vertices, 3):
            raise ValueError(f"positions must have shape ({self.n_vertices}, 3), got {x.shape}")
        v = np.zeros_like(x) if velocities is None else np.array(velocities, dtype=float)
        return State(x, v, 0.0)

    def merge_vertices(self, survivor: np.ndarray, x: np.ndarray, v: np.ndarray
                       ) -> tuple[ClothModel, np.ndarray, np.ndarray]:
        """Merge vertices that share a `survivor` index (n,) into one particle each (seams).

        Mass and momentum are conserved (the survivor sits at the mass-weighted mean); triangles
        keep their own rest shapes, so edges and hinges across the seam come from the rebuilt
        topology; a merged particle keeps the piece and uv of its lowest-numbered vertex."""
        n = self.n_vertices
        keep = np.full(survivor.max() + 1, n, dtype=np.int64)
        np.minimum.at(keep, survivor, np.arange(n))
        m = len(keep)
        mass = np.bincount(survivor, weights=self.mass, minlength=m)
        px = np.zeros((m, 3))
        pv = np.zeros((m, 3))
        np.add.at(px, survivor, self.mass[:, None] * x)
        np.add.at(pv, survivor, self.mass[:, None] * v)
        tris = survivor[self.triangles]
        good = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
        tris = tris[good]
        edges, edge_tris, hinges, hinge_tris = mesh_topology(tris, allow_nonmanifold=True)
        fixed = np.zeros(m, dtype=bool)
        np.logical_or.at(fixed, survivor, self.fixed)
        model = replace(self, triangles=tris, rest_tri_uv=self.rest_tri_uv[good],
                        tri_material=self.tri_material[good], mass=mass, edges=edges,
                        edge_triangles=edge_tris, hinges=hinges, hinge_triangles=hinge_tris, fixed=fixed,
                        piece=self.piece[keep], uv=self.uv[keep])
        return model, px / mass[:, None], pv / mass[:, None]

    def __repr__(self) -> str:
        return (f"ClothModel({self.n_vertices} vertices, {self.n_triangles} triangles, pieces "
                f"{', '.join(self.piece_names)}; {', '.join(m.name for m in self.materials)})")


@dataclass
class State:
    """Time-varying cloth: positions (n, 3) m, velocities (n, 3) m/s, time s.

    `previous` is the multistep history a solver left for the next step, (x, v, h) at the start
    of its last sub-step; a state made any other way has none, and BDF2 starts afresh from it.
    """

    x: np.ndarray
    v: np.ndarray
    t: float = 0.0
    info: dict = field(default_factory=dict)
    previous: tuple[np.ndarray, np.ndarray, float] | None = None

    def copy(self) -> State:
        return State(self.x.copy(), self.v.copy(), self.t, dict(self.info), self.previous)

    def __repr__(self) -> str:
        return f"State({len(self.x)} vertices, t={self.t:.6g} s)"


def mesh_topology(
    triangles: np.ndarray, allow_nonmanifold: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edges, their triangles, and bending hinges of a triangle mesh (whole-array NumPy).

    An edge shared by more than two triangles raises PatternError, unless allow_nonmanifold
    (seams where three panels meet): such an edge keeps its first two triangles and no hinge.
    """
    tris = np.asarray(triangles, dtype=np.int64)
    m = len(tris)
    half = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    opposite = np.concatenate([tris[:, 2], tris[:, 0], tris[:, 1]])
    owner = np.tile(np.arange(m), 3)
    key = np.sort(half, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, opposite, owner = key[order], opposite[order], owner[order]
    new = np.ones(len(key), dtype=bool)
    new[1:] = np.any(key[1:] != key[:-1], axis=1)
    edge_id = np.cumsum(new) - 1
    edges = key[new]
    counts = np.bincount(edge_id, minlength=len(edges))
    if np.any(counts > 2) and not allow_nonmanifold:
        bad = edges[np.argmax(counts > 2)]
        raise PatternError(f"non-manifold mesh: edge {tuple(bad)} belongs to more than 2 triangles")
    first = np.flatnonzero(new)
    edge_triangles = np.full((len(edges), 2), -1, dtype=np.int64)
    edge_triangles[:, 0] = owner[first]
    second = first[counts == 2] + 1
    edge_triangles[counts == 2, 1] = owner[second]
    inner = counts == 2
    edge_triangles[counts > 2, 1] = owner[first[counts > 2] + 1]
    hinges = np.column_stack(
        [edges[inner, 0], edges[inner, 1], opposite[first[inner]], opposite[second]]
    )
    hinge_triangles = edge_triangles[inner]
    return edges, edge_triangles, hinges.astype(np.int64), hinge_triangles


def build_cloth_model(
    rest_2d: np.ndarray,
    triangles: np.ndarray,
    materials: Material | Sequence[Material],
    *,
    tri_material: np.ndarray | None = None,
    warp: np.ndarray | Sequence[float] = (1.0, 0.0),
    fixed: np.ndarray | None = None,
    piece: np.ndarray | None = None,
    piece_names: Sequence[str] = ("cloth",),
) -> ClothModel:
    """Build a ClothModel from flat 2D rest coordinates (n, 2) in metres.

    `warp` is the warp direction in the rest_2d frame: one 2-vector, or one per triangle
    (m, 2). Triangles are reoriented counter-clockwise; masses are lumped (area * rho / 3).
    """
    p2 = np.asarray(rest_2d, dtype=float)
    tris = np.array(triangles, dtype=np.int64)
    n = len(p2)
    if p2.ndim != 2 or p2.shape[1] != 2:
        raise PatternError("rest coordinates must have shape (n, 2)")
    if tris.ndim != 2 or tris.shape[1] != 3 or tris.min(initial=0) < 0 or tris.max(initial=0) >= n:
        raise PatternError("triangles must be (m, 3) indices into the rest coordinates")
    mats = (materials,) if isinstance(materials, Material) else tuple(materials)
    tm = np.zeros(len(tris), dtype=np.int64) if tri_material is None else np.asarray(tri_material)
    corners = p2[tris]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if np.any(np.abs(signed) <= 1e-300):
        raise PatternError(f"{int(np.sum(np.abs(signed) <= 1e-300))} degenerate (zero-area) triangles")
    flip = signed < 0
    tris[flip] = tris[flip][:, [0, 2, 1]]
    corners = p2[tris]
    w = np.broadcast_to(np.asarray(warp, dtype=float), (len(tris), 2))
    w = w / np.linalg.norm(w, axis=1, keepdims=True)
    # Rotate each triangle so that its warp direction becomes +u.
    u = corners[..., 0] * w[:, None, 0] + corners[..., 1] * w[:, None, 1]
    vv = -corners[..., 0] * w[:, None, 1] + corners[..., 1] * w[:, None, 0]
    rest_tri_uv = np.stack([u, vv], axis=-1)
    area = 0.5 * np.abs(signed)
    rho = np.array([mats[i].areal_density for i in tm])
    mass = np.bincount(tris.ravel(), weights=np.repeat(area * rho / 3.0, 3), minlength=n)
    edges, edge_tris, hinges, hinge_tris = mesh_topology(tris)
    return ClothModel(
        triangles=tris,
        rest_tri_uv=rest_tri_uv,
        tri_material=tm.astype(np.int64),
        materials=mats,
        mass=mass,
        edges=edges,
        edge_triangles=edge_tris,
        hinges=hinges,
        hinge_triangles=hinge_tris,
        fixed=np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool),
        piece=np.zeros(n, dtype=np.int64) if piece is None else np.asarray(piece, dtype=np.int64),
        uv=p2.copy(),
        piece_names=tuple(piece_names),
    )
