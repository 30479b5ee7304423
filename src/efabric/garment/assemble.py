"""Meshed pieces placed in 3D + seams + materials -> one simulation-ready cloth."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from efabric.errors import ConfigError, PatternError
from efabric.garment.placement import Placement, place_piece
from efabric.garment.wrapping import wrap_pieces
from efabric.patterns.mesh import PieceMesh
from efabric.patterns.seams import Seam
from efabric.physics.material import Material
from efabric.physics.model import ClothModel, build_cloth_model


@dataclass(frozen=True)
class GarmentCloth:
    """The assembled cloth: model, initial positions (n, 3), seam vertex pairs (s, 2), belt vertices,
    and `offsets[name]`, the index of each piece's first node."""

    model: ClothModel
    positions: np.ndarray
    seam_pairs: np.ndarray
    belt: np.ndarray
    offsets: dict[str, int]


def assemble_garment(
    meshes: Mapping[str, PieceMesh],
    seams: Sequence[Seam],
    materials: Mapping[str, Material],
    positions: Mapping[str, np.ndarray],
    fixed: Sequence[tuple[str, int]] = (),
) -> GarmentCloth:
    """Concatenate pieces (node order kept) into one ClothModel with per-piece warp and material.

    `positions[name]` are the piece's 3D node positions; `fixed` lists (piece, node) pairs.
    """
    names = list(meshes)
    offsets, start = {}, 0
    for name in names:
        offsets[name] = start
        start += len(meshes[name].vertices)
    mats = list(dict.fromkeys(materials[name] for name in names))
    verts, tris, warp, tri_mat, piece, x = [], [], [], [], [], []
    for k, name in enumerate(names):
        mesh = meshes[name]
        verts.append(mesh.vertices)
        tris.append(mesh.triangles + offsets[name])
        warp.append(np.tile(mesh.grain, (len(mesh.triangles), 1)))
        tri_mat.append(np.full(len(mesh.triangles), mats.index(materials[name])))
        piece.append(np.full(len(mesh.vertices), k))
        p = np.asarray(positions[name], dtype=float)
        if p.shape != (len(mesh.vertices), 3):
            raise ConfigError(f"placed positions have shape {p.shape}", item=name)
        x.append(p)
    fixed_mask = np.zeros(start, dtype=bool)
    for name, node in fixed:
        if name not in offsets or not 0 <= node < len(meshes[name].vertices):
            raise ConfigError(f"fixed vertex {name}:{node} does not exist")
        fixed_mask[offsets[name] + node] = True
    model = build_cloth_model(
        np.concatenate(verts), np.concatenate(tris), mats, tri_material=np.concatenate(tri_mat),
        warp=np.concatenate(warp), fixed=fixed_mask, piece=np.concatenate(piece), piece_names=names,
    )
    belt = [offsets[n] + meshes[n].belt for n in names if len(meshes[n].belt)]
    return GarmentCloth(
        model=model,
        positions=np.concatenate(x),
        seam_pairs=seam_vertex_pairs(meshes, seams, offsets),
        belt=np.concatenate(belt).astype(np.int64) if belt else np.zeros(0, dtype=np.int64),
        offsets=offsets,
    )


def seam_vertex_pairs(
    meshes: Mapping[str, PieceMesh], seams: Sequence[Seam], offsets: Mapping[str, int]
) -> np.ndarray:
    """Global node pairs (s, 2) sewn together: vertex k of range a with vertex k of range b (a
    vertex paired with itself left out)."""
    pairs = []
    for seam in seams:
        for r in (seam.a, seam.b):
            if r.piece not in meshes:
                raise PatternError(f"seam {seam.name or '?'} names a missing piece", item=r.piece)
        ma, mb = meshes[seam.a.piece], meshes[seam.b.piece]
        ia = seam.a.indices(len(ma.boundary))
        ib = seam.b.indices(len(mb.boundary))
        if len(ia) != len(ib):
            raise PatternError(
                f"seam {seam.name or '?'} joins {len(ia)} to {len(ib)} vertices; resample it first"
            )
        a = offsets[seam.a.piece] + ma.boundary[ia]
        b = offsets[seam.b.piece] + mb.boundary[ib]
        pairs.append(np.column_stack([a, b]))
    if not pairs:
        return np.zeros((0, 2), dtype=np.int64)
    out = np.concatenate(pairs).astype(np.int64)
    out = out[out[:, 0] != out[:, 1]]  # a dart's tip, where both legs end, is sewn to nothing
    return np.unique(np.sort(out, axis=1), axis=0) if len(out) else out


def place_garment(
    meshes: Mapping[str, PieceMesh], placements: Mapping[str, Placement], avatar
) -> dict[str, np.ndarray]:
    """3D node positions of every piece from its placement around the avatar; pieces placed by a
    transform and wrapped (without an extent of their own) are bent around the body together
    (`wrapping.wrap_pieces`: along an arm around it, else around the torso)."""
    missing = [n for n in meshes if n not in placements]
    if missing:
        raise ConfigError(f"no placement for pieces: {', '.join(missing)}")
    # in the pieces' order, not a set's: the wrap depends on it (the pieces' mean normal takes the
    # first one's side), and a set of names iterates in an order that changes with the hash seed
    together = [n for n in meshes if placements[n].transform is not None and placements[n].wrap
                and not placements[n].extent]
    out = {n: place_piece(m.vertices, m.grain, replace(placements[n], wrap=False) if n in together
                          else placements[n], avatar) for n, m in meshes.items()}
    if together:
        out |= wrap_pieces({n: out[n] for n in together}, {n: placements[n].clearance for n in together},
                           avatar)
    return out
