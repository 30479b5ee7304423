"""Open Inventor 2.1 ASCII (.iv) export: per-piece IndexedFaceSets over one coordinate set; several
frames become a Blinker cycling through one Coordinate3 per frame (uniform frame spacing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from efabric.io.animation import Animation
from efabric.io.outputs import atomic_file
from efabric.io.text_mesh import face_indices, piece_colour, points


def inventor_text(anim: Animation, frames: list[int]) -> str:
    """The whole .iv file for the chosen frames."""
    out = ["#Inventor V2.1 ascii\n\n", "# efabric garment; lengths in metres\n", "Separator {\n",
           "  ShapeHints { vertexOrdering COUNTERCLOCKWISE shapeType UNKNOWN_SHAPE_TYPE creaseAngle 0.8 }\n"]
    if len(frames) > 1:
        times = np.asarray(anim.times[frames], np.float64)
        period = max(float(times[-1] - times[0]) * len(frames) / (len(frames) - 1), 1e-9)
        out.append(f"  Blinker {{\n    speed {1.0 / period!r}\n")
        for k in frames:
            out.append(f"    Coordinate3 {{ point [\n{points(anim.positions[k], '      ')}    ] }}\n")
        out.append("  }\n")
    else:
        out.append(f"  Coordinate3 {{ point [\n{points(anim.positions[frames[0]], '    ')}  ] }}\n")
    out.append(f"  TextureCoordinate2 {{ point [\n{points(anim.topology.uv, '    ')}  ] }}\n")
    for p, name, tris in anim.piece_triangles():
        r, g, b = piece_colour(p)
        out.append(f"  DEF {_identifier(name)} Separator {{\n    Material {{ diffuseColor {r} {g} {b} }}\n")
        out.append(f"    IndexedFaceSet {{ coordIndex [\n{face_indices(tris, '      ')}    ] }}\n  }}\n")
    out.append("}\n")
    return "".join(out)


def _identifier(name: str) -> str:
    """An Inventor node name: letters, digits and underscores, not starting with a digit."""
    safe = "".join(ch if ch.isascii() and (ch.isalnum() or ch == "_") else "_" for ch in name)
    return safe if safe and not safe[0].isdigit() else f"piece_{safe}"


def write_iv(path: str | Path, anim: Animation, frames: list[int] | None = None) -> None:
    """Write an Open Inventor file of the chosen frames (default: all, as a Blinker)."""
    with atomic_file(path, "w") as fh:
        fh.write(inventor_text(anim, anim.frame_list(frames)))
