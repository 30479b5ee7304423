"""Avatar meshes from OBJ, PLY, STL and glTF/GLB files (trimesh), checked for use as colliders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from efabric.avatar.body import Avatar, AvatarError

UNIT_SCALE = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "inch": 0.0254}
SUFFIXES = {".obj", ".ply", ".stl", ".gltf", ".glb", ".off"}
PLAUSIBLE_HEIGHT = (0.4, 2.6)  # m: a child's to a very tall adult's standing height
MAX_OPEN_FRACTION = 0.01  # boundary edges allowed, as a fraction of all edges ("nearly closed")


def guess_units(height: float) -> str | None:
    """The unit under which a body `height` (file units) is a plausible human height, or None."""
    for name in ("m", "cm", "mm", "dm", "inch"):
        if PLAUSIBLE_HEIGHT[0] <= height * UNIT_SCALE[name] <= PLAUSIBLE_HEIGHT[1]:
            return name
    return None


def load_avatar(
    path: str | Path, *, units: str | None = None, up: str | None = None, recentre: bool = True
) -> Avatar:
    """Read a body mesh, convert it to metres and z up, check it and find its landmarks.

    units: "m", "dm", "cm", "mm", "inch" or None (guessed from the height). up: "y", "z" or None
    (the longer of the y and z extents). recentre puts the feet on z = 0 and the bounding-box
    centre on x = y = 0. Raises AvatarError naming the file.
    """
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise AvatarError(f"unsupported mesh format {path.suffix!r} (use OBJ, PLY, STL, glTF/GLB)", path=path)
    if not path.is_file():
        raise AvatarError("file not found", path=path)
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds of errors on broken files
        raise AvatarError(f"cannot read mesh: {exc}", path=path) from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise AvatarError("no triangles in the file", path=path)
    vertices, faces, info = _checked_mesh(mesh, path)
    vertices = _to_z_up(vertices, up, path)
    height = float(np.ptp(vertices[:, 2]))
    if units is None:
        units = guess_units(height)
        if units is None:
            raise AvatarError(f"height {height:g} is not a human height in any known unit; pass units=",
                              path=path)
        info["units_guessed"] = units
    elif units not in UNIT_SCALE:
        raise AvatarError(f"unknown units {units!r} (one of {', '.join(UNIT_SCALE)})", path=path)
    vertices = vertices * UNIT_SCALE[units]
    if recentre:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        vertices = vertices - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    from efabric.avatar.landmarks import detect_landmarks

    avatar = Avatar(vertices, faces, source=str(path), info=info)
    try:
        avatar.landmarks, avatar.sections = detect_landmarks(vertices, faces)
    except ValueError as exc:
        info["landmarks_error"] = str(exc)
    return avatar


def _checked_mesh(mesh: trimesh.Trimesh, path: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    """Drop degenerate faces, check closedness and make the winding consistent and outward."""
    if not np.all(np.isfinite(mesh.vertices)):
        raise AvatarError("non-finite vertex coordinates", path=path)
    info: dict = {}
    keep = mesh.nondegenerate_faces()
    if not np.all(keep):
        info["degenerate_faces_removed"] = int(np.sum(~keep))
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
    if len(mesh.faces) < 4 or np.min(np.ptp(mesh.vertices, axis=0)) <= 0:
        raise AvatarError("mesh is flat or has fewer than 4 usable triangles", path=path)
    edge_count = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
    boundary = int(np.sum(edge_count == 1))
    nonmanifold = int(np.sum(edge_count > 2))
    info["boundary_edges"] = boundary
    info["nonmanifold_edges"] = nonmanifold
    if boundary > MAX_OPEN_FRACTION * len(edge_count):
        holes = len(trimesh.graph.connected_components(mesh.edges_unique[edge_count == 1]))
        raise AvatarError(
            f"mesh is not closed: {boundary} boundary edges in {holes} holes "
            f"(at most {MAX_OPEN_FRACTION:.0%} of {len(edge_count)} edges allowed)", path=path)
    if nonmanifold > MAX_OPEN_FRACTION * len(edge_count):
        raise AvatarError(f"{nonmanifold} edges are shared by more than two triangles", path=path)
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        info["winding_fixed"] = True
        if not mesh.is_winding_consistent:
            raise AvatarError("triangle winding cannot be made consistent (non-orientable mesh)", path=path)
    if _signed_volume(mesh.vertices, mesh.faces) < 0:
        mesh.invert()
        info["inverted"] = True
    return np.array(mesh.vertices, dtype=float), np.array(mesh.faces, dtype=np.int64), info


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume by the divergence theorem; negative for inward-facing triangles, m^3."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _to_z_up(vertices: np.ndarray, up: str | None, path: Path) -> np.ndarray:
    """Rotate a y-up mesh (facing +z) to z up (facing -y); x, the body's width, stays."""
    extent = np.ptp(vertices, axis=0)
    if up is None:
        up = "y" if extent[1] > extent[2] else "z"
    if up == "z":
        return vertices
    if up != "y":
        raise AvatarError(f"unknown up axis {up!r} (y or z)", path=path)
    return np.column_stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]])
