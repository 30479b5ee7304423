"""Avatar meshes from OBJ, PLY, STL and glTF/GLB files (trimesh), checked for use as colliders."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import trimesh

from efabric.avatar.body import Avatar, AvatarError

UNIT_SCALE = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "inch": 0.0254}
SUFFIXES = {".obj", ".ply", ".stl", ".gltf", ".glb", ".off"}
PLAUSIBLE_HEIGHT = (0.4, 2.6)  # m: a child's to a very tall adult's standing height
MAX_OPEN_FRACTION = 0.01  # boundary edges allowed, as a fraction of all edges ("nearly closed")
MAX_COORDINATE = 1e9  # file units: beyond it a body in any unit is a damaged file
MAX_FILE_BYTES = 2**30
FORMAT_NAMES = {".obj": "OBJ", ".ply": "PLY", ".stl": "STL", ".gltf": "glTF", ".glb": "GLB", ".off": "OFF"}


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
    mesh = read_mesh(path)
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
    except (ValueError, IndexError) as exc:  # landmarks are optional: a body without them still loads
        info["landmarks_error"] = f"{type(exc).__name__}: {exc}" if isinstance(exc, IndexError) else str(exc)
    return avatar


def read_mesh(path: Path) -> trimesh.Trimesh:
    """The triangles of a mesh file with vertices merged; AvatarError naming the real problem for a
    damaged file, a non-finite or absurd vertex, a face naming a missing vertex, or no triangles.

    Vertices are checked before trimesh's processing, which would silently drop the triangles of a
    NaN vertex and leave a hole."""
    kind = FORMAT_NAMES.get(path.suffix.lower(), path.suffix)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise AvatarError(f"cannot read the file ({exc.strerror or exc})", path=path) from None
    if size > MAX_FILE_BYTES:
        raise AvatarError(f"{kind} file of {size / 2**20:.0f} MiB, more than {MAX_FILE_BYTES >> 20} MiB",
                          path=path)
    if kind in ("glTF", "GLB"):
        check_gltf(path)
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except MemoryError:
        raise AvatarError(f"the {kind} file asks for more memory than there is (damaged?)",
                          path=path) from None
    except Exception as exc:  # trimesh raises many kinds of errors on broken files
        raise AvatarError(f"cannot read the {kind} file: {_reason(exc, kind)}", path=path) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise AvatarError(f"no triangles in the {kind} file", path=path)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise AvatarError(f"vertices must have three coordinates, the {kind} file gives "
                          f"{v.shape[1] if v.ndim == 2 else 'none'}", path=path)
    bad = ~np.all(np.isfinite(v), axis=1)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise AvatarError(f"{int(bad.sum())} vertex(es) with non-finite coordinates (NaN or inf), the "
                          f"first is vertex {k}: ({', '.join(f'{c:g}' for c in v[k])})", path=path)
    if len(v) and np.abs(v).max() > MAX_COORDINATE:
        k = int(np.abs(v).max(axis=1).argmax())
        raise AvatarError(f"vertex {k} lies {np.abs(v[k]).max():.3g} file units from the origin, beyond "
                          f"{MAX_COORDINATE:g}", path=path)
    if f.ndim != 2 or f.shape[1] != 3 or f.min() < 0 or f.max() >= len(v):
        raise AvatarError("a face names a vertex the file does not have", path=path)
    try:
        mesh.process()
    except Exception as exc:
        raise AvatarError(f"cannot use the {kind} mesh: {_reason(exc, kind)}", path=path) from None
    if len(mesh.faces) == 0:
        raise AvatarError(f"no triangles in the {kind} file", path=path)
    return mesh


def _reason(exc: BaseException, kind: str) -> str:
    """One line saying why trimesh failed; its internal errors on damaged files read as such."""
    text = " ".join(str(exc).split())
    text = text if len(text) <= 160 else text[:157] + "..."
    if isinstance(exc, OSError):
        return exc.strerror or text
    if isinstance(exc, ModuleNotFoundError):  # an optional package trimesh uses for this file
        return f"reading it needs the Python package {exc.name!r}, which is not installed"
    if isinstance(exc, KeyError):
        return f"damaged or incomplete, no entry {text}"
    return f"damaged or not a valid {kind} file ({type(exc).__name__}: {text or 'no detail'})"


GLTF_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
GLTF_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def check_gltf(path: Path) -> None:
    """AvatarError for a glTF/GLB file whose container or mesh references are broken: bad GLB
    header or chunks, JSON that is not an object, no meshes, a primitive's POSITION or indices naming
    a missing accessor, an accessor reading past its buffer view, a view past its buffer."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AvatarError(f"cannot read the file ({exc.strerror or exc})", path=path) from None
    binary = None
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise AvatarError("not a GLB file (no glTF header)", path=path)
        version, length = struct.unpack_from("<II", data, 4)
        if version != 2:
            raise AvatarError(f"GLB version {version}, only version 2 is read", path=path)
        if length > len(data):
            raise AvatarError(f"GLB file truncated: {len(data)} of {length} bytes", path=path)
        chunk_len, chunk_type = struct.unpack_from("<II", data, 12)
        if chunk_type != 0x4E4F534A or 20 + chunk_len > length:
            raise AvatarError("GLB file without a whole JSON chunk (damaged)", path=path)
        text = data[20:20 + chunk_len]
        rest = 20 + chunk_len
        if rest + 8 <= length:
            bin_len, bin_type = struct.unpack_from("<II", data, rest)
            if bin_type == 0x004E4942:
                if rest + 8 + bin_len > length:
                    raise AvatarError("GLB binary chunk truncated", path=path)
                binary = bin_len
    else:
        text = data
    try:
        doc = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise AvatarError(f"the glTF JSON is unreadable ({type(exc).__name__})", path=path) from None
    if not isinstance(doc, dict):
        raise AvatarError("the glTF JSON is not an object", path=path)

    def items(key: str) -> list:
        value = doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise AvatarError(f"glTF `{key}` must be a list of objects", path=path)
        return value

    meshes, accessors, views, buffers = (items(k) for k in ("meshes", "accessors", "bufferViews", "buffers"))
    if not meshes:
        raise AvatarError("the glTF file has no meshes", path=path)

    def index(value, among: list, where: str, kind: str) -> dict:
        if not (isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(among)):
            raise AvatarError(f"{where} names {kind} {value!r}, the file has {len(among)}", path=path)
        return among[value]

    def buffer_length(k: int, buf: dict) -> int:
        n = buf.get("byteLength")
        if not (isinstance(n, int) and n >= 0):
            raise AvatarError(f"glTF buffer {k} has no byteLength", path=path)
        if "uri" not in buf and binary is not None and n > binary:
            raise AvatarError(f"glTF buffer {k} is longer than the GLB binary chunk", path=path)
        return n

    for m, mesh in enumerate(meshes):
        prims = mesh.get("primitives")
        if not isinstance(prims, list) or not all(isinstance(q, dict) for q in prims):
            raise AvatarError(f"glTF mesh {m} has no primitives list", path=path)
        for q, prim in enumerate(prims):
            attrs = prim.get("attributes")
            if not isinstance(attrs, dict) or "POSITION" not in attrs:
                raise AvatarError(f"glTF mesh {m} primitive {q} has no POSITION attribute", path=path)
            refs = [attrs["POSITION"]] + ([prim["indices"]] if "indices" in prim else [])
            for ref in refs:
                acc = index(ref, accessors, f"glTF mesh {m} primitive {q}", "accessor")
                count, ctype = acc.get("count"), acc.get("componentType")
                if not (isinstance(count, int) and 0 <= count <= 10**8) or ctype not in GLTF_COMPONENT_BYTES \
                        or acc.get("type") not in GLTF_TYPE_SIZE:
                    raise AvatarError(f"glTF accessor {ref} has a bad count, componentType or type",
                                      path=path)
                if "bufferView" not in acc:
                    continue
                view = index(acc["bufferView"], views, f"glTF accessor {ref}", "bufferView")
                buf_k = view.get("buffer")
                buf = index(buf_k, buffers, f"glTF bufferView {acc['bufferView']}", "buffer")
                offset, length = view.get("byteOffset", 0), view.get("byteLength")
                if not (isinstance(offset, int) and isinstance(length, int) and offset >= 0 and length >= 0
                        and offset + length <= buffer_length(buf_k, buf)):
                    raise AvatarError(f"glTF bufferView {acc['bufferView']} lies outside its buffer",
                                      path=path)
                item = GLTF_COMPONENT_BYTES[ctype] * GLTF_TYPE_SIZE[acc["type"]]
                stride = view.get("byteStride") or item
                start = acc.get("byteOffset", 0)
                if not isinstance(start, int) or not isinstance(stride, int) or (
                        count and start + (count - 1) * stride + item > length):
                    raise AvatarError(f"glTF accessor {ref} reads past its bufferView ({count} items)",
                                      path=path)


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
