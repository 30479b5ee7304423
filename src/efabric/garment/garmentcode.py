"""A GarmentCode pattern ready for dressing: its panels regularised and meshed, each placed by the
specification's own 3D transform, turned from GarmentCode's y-up frame to efabric's z-up frame.

Use with a GarmentCode body loaded by `load_avatar(path, units="m", up="y", recentre=False)`, so
that the body and the panels share the frame the specification was written for.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from efabric.garment.job import PreparedGarment
from efabric.garment.placement import Placement
from efabric.patterns.garmentcode import load_garmentcode
from efabric.patterns.mesh import mesh_piece
from efabric.patterns.regularise import regularise_pattern

# y up, facing +z  ->  z up, facing -y (as efabric.avatar.loading turns y-up bodies)
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
FACING = np.cos(np.radians(30.0))


def garmentcode_garment(
    spec: str | Path, spacing: float = 0.04, min_angle: float = 28.0,
    lift: float | Mapping[str, float] = 0.0, wrap: float | Mapping[str, float] | None = None,
) -> tuple[PreparedGarment, dict[str, Placement]]:
    """Pieces, seams and meshes of a GarmentCode specification at `spacing` m, and per piece the
    explicit placement x3 = A R (x, y, 0) + A t + (0, 0, lift) of its panel (A: y up to z up).

    GarmentCode puts the front and back panels in planes before and behind the body, shoulder
    seams at shoulder height, so the seam springs would press the straps onto the body; a lift
    (0.1 m for the pencil dress on mean_all) lets them meet above the shoulders, then it drops.
    With `wrap` (a clearance, m) the panels facing front or back (normal within 30 degrees of
    the y axis) are then bent around the body part they lie over at that clearance, when placed
    (`wrapping.wrap_pieces`: sleeves around the arm, the others around the torso). `lift` and
    `wrap` may be given per panel (mappings from panel names; panels not named: no lift, flat)."""
    gc = load_garmentcode(spec)
    pattern, seams = regularise_pattern(gc.pattern, gc.seams, spacing=spacing)
    meshes = {p.name: mesh_piece(p, min_angle, edge_length=spacing) for p in pattern.pieces}
    placements = {}
    for name, mesh in meshes.items():
        if tuple(mesh.grain) != (0.0, 1.0):
            # Placement transforms act on grain-frame coordinates; GarmentCode panels have none
            raise ValueError(f"piece {name} has a grain line; GarmentCode panels are expected without")
        panel = gc.placements[name]
        t = np.eye(4)
        t[:3, :3] = Y_UP_TO_Z_UP @ panel.matrix()
        t[:3, 3] = Y_UP_TO_Z_UP @ np.asarray(panel.translation) + (0.0, 0.0, _of(lift, name, 0.0))
        clearance = _of(wrap, name, None)
        if clearance is not None and abs(t[1, 2]) > FACING:  # normal A R (0, 0, 1) near y
            placements[name] = Placement(transform=tuple(map(tuple, t)), wrap=True, clearance=clearance)
        else:
            placements[name] = Placement(transform=tuple(map(tuple, t)))
    return PreparedGarment(pattern, seams, meshes), placements


def _of(value, name: str, default):
    """A per-panel setting: the value itself, or the mapping's entry for the panel."""
    return value.get(name, default) if isinstance(value, Mapping) else value
