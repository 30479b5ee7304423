"""Piece meshing behind a small interface; the default mesher is Shewchuk's Triangle (constrained
quality Delaunay, no Steiner points on the boundary, so outline and hole vertices are kept exactly)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.pieces import Piece
from efabric.patterns.validate import check_outline

# Triangle's refinement may not terminate above about 34 degrees (Triangle's documentation).
MAX_MIN_ANGLE = 34.0

# Vertex markers written to .1.node/.1.poly: 0 interior, then these.
OUTLINE_MARKER, HOLE_MARKER, BELT_MARKER = 1, 2, 3


@dataclass(frozen=True)
class PieceMesh:
    """A triangulated piece in its own 2D frame, metres.

    `boundary[i]` is the node of outline vertex i, `holes[k][j]` the node of vertex j of hole k,
    `belt` the nodes of the piece's belt/sleeve points; `grain` the warp direction (unit 2D vector).
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    boundary: np.ndarray
    holes: tuple[np.ndarray, ...]
    grain: tuple[float, float]
    belt: np.ndarray

    def __repr__(self) -> str:
        return f"PieceMesh({self.name!r}, {len(self.vertices)} nodes, {len(self.triangles)} triangles)"

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Boundary segments (s, 2) node pairs around outline then holes, and their markers:
        1 outline, 2 hole, 3 an outline edge between two belt/sleeve points."""
        loops = [(self.boundary, OUTLINE_MARKER)] + [(h, HOLE_MARKER) for h in self.holes]
        segs = np.concatenate([np.column_stack([loop, np.roll(loop, -1)]) for loop, _ in loops]).astype(int)
        marks = np.concatenate([np.full(len(loop), m) for loop, m in loops]).astype(int)
        belt = np.isin(segs, self.belt).all(axis=1) & (marks == OUTLINE_MARKER)
        marks[belt] = BELT_MARKER
        return segs, marks

    def vertex_markers(self) -> np.ndarray:
        """0 interior, 1 outline, 2 hole boundary, 3 belt/sleeve point."""
        marks = np.zeros(len(self.vertices), dtype=int)
        marks[self.boundary] = OUTLINE_MARKER
        for h in self.holes:
            marks[h] = HOLE_MARKER
        marks[self.belt] = BELT_MARKER
        return marks


Mesher = Callable[[Piece, float, float | None], PieceMesh]
"""A mesher takes (piece, min_angle_deg, max_area_m2 or None) and returns a PieceMesh whose first
nodes are the outline's then the holes' vertices, unchanged."""


def loop_segments(sizes: list[int]) -> np.ndarray:
    """Segments (s, 2) closing consecutive loops of the given sizes, vertices numbered loop after loop."""
    segs, start = [], 0
    for n in sizes:
        i = np.arange(start, start + n)
        segs.append(np.column_stack([i, np.roll(i, -1)]))
        start += n
    return np.concatenate(segs)


def interior_point(loop: np.ndarray) -> np.ndarray:
    """A point strictly inside a simple polygon: centroid of the largest triangle of its triangulation."""
    import triangle

    t = triangle.triangulate({"vertices": loop, "segments": loop_segments([len(loop)])}, "pQ")
    corners = t["vertices"][t["triangles"]]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    k = int(np.argmax(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])))
    return corners[k].mean(axis=0)


def _positional(x: float) -> str:
    return np.format_float_positional(x, trim="-")


def triangle_mesher(piece: Piece, min_angle: float, max_area: float | None) -> PieceMesh:
    """Mesh with Triangle: switches p (segments), q<angle>, a<area>, Y (no boundary Steiner points), Q."""
    import triangle

    loops = [piece.outline, *piece.holes]
    data = {"vertices": np.vstack(loops), "segments": loop_segments([len(p) for p in loops])}
    if piece.holes:
        data["holes"] = np.array([interior_point(h) for h in piece.holes])
    # Triangle's switch parser reads digits and '.', no exponent: write numbers positionally
    flags = f"pq{_positional(min_angle)}YQ" + ("" if max_area is None else f"a{_positional(max_area)}")
    out = triangle.triangulate(data, flags)
    n_in = len(data["vertices"])
    if len(out["vertices"]) < n_in:
        raise PatternError("Triangle dropped input vertices (duplicate points?)", item=piece.name)
    sizes = np.cumsum([0] + [len(p) for p in loops])
    boundary = np.arange(len(piece.outline))
    return PieceMesh(
        name=piece.name,
        vertices=np.asarray(out["vertices"], dtype=float),
        triangles=np.asarray(out["triangles"], dtype=int),
        boundary=boundary,
        holes=tuple(np.arange(sizes[k], sizes[k + 1]) for k in range(1, len(loops))),
        grain=piece.grain,
        belt=boundary[list(piece.belt_points)],
    )


MAX_TRIANGLES = 2_000_000  # per piece: about 1 GB of mesh and far beyond what a garment simulates


def mesh_piece(
    piece: Piece,
    min_angle: float = 28.0,
    max_area: float | None = None,
    edge_length: float | None = None,
    mesher: Mesher = triangle_mesher,
    max_triangles: int = MAX_TRIANGLES,
) -> PieceMesh:
    """Quality triangulation of a piece: no angle below `min_angle` deg (except at sharper input
    corners), triangles no larger than `max_area` m^2 or sqrt(3)/4 `edge_length`^2 (equilateral).
    A size that would make more than `max_triangles` (estimated as area / max_area) is refused."""
    if max_area is not None and edge_length is not None:
        raise PatternError("give max area or edge length, not both", item=piece.name)
    if not 0.0 <= min_angle <= MAX_MIN_ANGLE:
        raise PatternError(f"minimum angle {min_angle} deg is outside 0..{MAX_MIN_ANGLE}", item=piece.name)
    if edge_length is not None:
        if not (edge_length > 0 and np.isfinite(edge_length)):
            raise PatternError("edge length must be finite and > 0", item=piece.name)
        max_area = np.sqrt(3.0) / 4.0 * edge_length**2
    if max_area is not None and not (max_area > 0 and np.isfinite(max_area)):
        raise PatternError("max area must be finite and > 0", item=piece.name)
    if max_area is not None and abs(piece.area) / max_area > max_triangles:
        raise PatternError(f"meshing to triangles of {max_area:.3g} m^2 would make about "
                           f"{abs(piece.area) / max_area:.3g} triangles (limit {max_triangles:,}): use a "
                           "larger edge length or max area", item=piece.name)
    check_outline(piece.name, piece.outline)
    for k, hole in enumerate(piece.holes):
        check_outline(f"{piece.name} hole {k}", hole)
    points = np.vstack([piece.outline, *piece.holes])
    if len(np.unique(points, axis=0)) < len(points):
        raise PatternError("outline or holes repeat a point", item=piece.name)
    return mesher(piece, float(min_angle), None if max_area is None else float(max_area))


def triangle_angles(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Interior angles (m, 3) in degrees, column k at corner k of each triangle."""
    p = vertices[triangles]
    out = np.empty(triangles.shape, dtype=float)
    for k in range(3):
        u = p[:, (k + 1) % 3] - p[:, k]
        w = p[:, (k + 2) % 3] - p[:, k]
        cross = np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
        out[:, k] = np.degrees(np.arctan2(cross, np.einsum("ij,ij->i", u, w)))
    return out


def triangle_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed areas of triangles, m^2 (positive when counter-clockwise)."""
    p = vertices[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


@dataclass(frozen=True)
class MeshQuality:
    """Mesh figures: min angle over triangles not touching an input corner sharper than the bound,
    how many triangles touch such a corner, how many of the others are still below the bound (Triangle
    cannot split boundary segments near a sharp corner), whether input vertices are bit-for-bit
    unchanged, and the relative area error."""

    min_angle_deg: float | None  # None when every triangle touches a sharp corner
    sharp_corner_triangles: int
    below_bound_triangles: int
    boundary_preserved: bool
    area_relative_error: float


def mesh_quality(mesh: PieceMesh, piece: Piece, min_angle: float) -> MeshQuality:
    """Quality figures of `mesh` against its source `piece` and the requested angle bound (deg)."""
    angles = triangle_angles(mesh.vertices, mesh.triangles)
    input_nodes = np.concatenate([mesh.boundary, *mesh.holes])
    # the domain's interior angle at a boundary node is the sum of its triangles' angles there
    corner_angle = np.bincount(mesh.triangles.ravel(), angles.ravel(), minlength=len(mesh.vertices))
    sharp = np.zeros(len(mesh.vertices), dtype=bool)
    sharp[input_nodes] = corner_angle[input_nodes] < min_angle
    at_sharp = sharp[mesh.triangles].any(axis=1)
    rest = angles[~at_sharp].min(axis=1)
    expected = np.vstack([piece.outline, *piece.holes])
    preserved = bool(np.array_equal(mesh.vertices[input_nodes], expected))
    area = float(triangle_areas(mesh.vertices, mesh.triangles).sum())
    return MeshQuality(
        min_angle_deg=float(rest.min()) if rest.size else None,
        sharp_corner_triangles=int(at_sharp.sum()),
        below_bound_triangles=int((rest < min_angle).sum()),
        boundary_preserved=preserved,
        area_relative_error=abs(area - piece.area) / piece.area,
    )
