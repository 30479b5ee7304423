"""3D Studio (.3ds) binary export of one frame: a chunk tree (id u16, length u32 including the 6-byte
chunk header), one material per piece and one triangle-mesh object per piece.

3DS stores vertex and face counts as u16, so an object holds at most 65,535 vertices and faces:
a piece beyond either limit is split into objects of at most 21,845 triangles (3 x 21,845 = 65,535
corners, so no object can exceed the vertex limit).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from efabric.io.animation import Animation
from efabric.io.outputs import atomic_file
from efabric.io.text_mesh import piece_colour

MAIN, VERSION, EDITOR, MESH_VERSION, MATERIAL, MAT_NAME, MAT_DIFFUSE, COLOR_24 = (
    0x4D4D, 0x0002, 0x3D3D, 0x3D3E, 0xAFFF, 0xA000, 0xA020, 0x0011)
OBJECT, TRI_MESH, VERTICES, FACES, FACE_MATERIAL, MAPPING, LOCAL_AXES = (
    0x4000, 0x4100, 0x4110, 0x4120, 0x4130, 0x4140, 0x4160)
MAX_COUNT = 65535
_TRIS_PER_OBJECT = MAX_COUNT // 3


def chunk(cid: int, *parts: bytes) -> bytes:
    """A chunk: id, total length (header included), then its data and sub-chunks."""
    body = b"".join(parts)
    return struct.pack("<HI", cid, 6 + len(body)) + body


def _cstring(s: str, limit: int) -> bytes:
    return s.encode("ascii", errors="replace")[:limit] + b"\0"


def _mesh_object(name: str, material: str, xyz: np.ndarray, uv: np.ndarray, tris: np.ndarray) -> bytes:
    used, local = np.unique(tris, return_inverse=True)
    local = local.reshape(-1, 3)
    faces = np.zeros((len(local), 4), "<u2")
    faces[:, :3] = local
    faces[:, 3] = 0x7  # edge-visibility flags for edges AB, BC, CA
    axes = np.array([1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0], "<f4")
    return chunk(OBJECT, _cstring(name, 10), chunk(
        TRI_MESH,
        chunk(VERTICES, struct.pack("<H", len(used)), np.asarray(xyz[used], "<f4").tobytes()),
        chunk(MAPPING, struct.pack("<H", len(used)), np.asarray(uv[used], "<f4").tobytes()),
        chunk(LOCAL_AXES, axes.tobytes()),
        chunk(FACES, struct.pack("<H", len(faces)), faces.tobytes(),
              chunk(FACE_MATERIAL, _cstring(material, 16), struct.pack("<H", len(faces)),
                    np.arange(len(faces), dtype="<u2").tobytes())),
    ))


def tds_bytes(anim: Animation, frame: int) -> bytes:
    """The .3ds file of one frame."""
    k = anim.frame_index(frame)
    xyz = anim.positions[k]
    materials, objects = [], []
    for p, name, tris in anim.piece_triangles():
        mat = f"M{p}_{name}"[:16]
        rgb = bytes(int(round(255 * c)) for c in piece_colour(p))
        materials.append(chunk(MATERIAL, chunk(MAT_NAME, _cstring(mat, 16)),
                               chunk(MAT_DIFFUSE, chunk(COLOR_24, rgb))))
        fits = len(tris) <= MAX_COUNT and len(np.unique(tris)) <= MAX_COUNT
        block = len(tris) if fits else _TRIS_PER_OBJECT
        for j, start in enumerate(range(0, len(tris), block)):
            objects.append(_mesh_object(f"P{p}_{j}", mat, xyz, anim.topology.uv, tris[start : start + block]))
    editor = chunk(EDITOR, chunk(MESH_VERSION, struct.pack("<I", 3)), *materials, *objects)
    return chunk(MAIN, chunk(VERSION, struct.pack("<I", 3)), editor)


def write_3ds(path: str | Path, anim: Animation, frame: int) -> None:
    """Write one frame as a .3ds file."""
    with atomic_file(path) as fh:
        fh.write(tds_bytes(anim, frame))
