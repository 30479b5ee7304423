"""VRML97 (.wrl) export: one IndexedFaceSet per piece sharing one Coordinate node, animated by a
CoordinateInterpolator driven by a looping TimeSensor (ISO/IEC 14772-1:1997)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from efabric.io.animation import Animation
from efabric.io.outputs import atomic_file
from efabric.io.text_mesh import face_indices, piece_colour, points


def vrml_text(anim: Animation, frames: list[int]) -> str:
    """The whole .wrl file for the chosen frames; a single frame gives a static scene."""
    out = ["#VRML V2.0 utf8\n", "# efabric garment animation; lengths in metres\n",
           "DEF Garment Transform {\n  children [\n"]
    first = True
    for p, name, tris in anim.piece_triangles():
        r, g, b = piece_colour(p)
        out.append(f"    # piece {name}\n    Shape {{\n      appearance Appearance {{ material Material "
                   f"{{ diffuseColor {r} {g} {b} }} }}\n")
        out.append("      geometry IndexedFaceSet {\n        solid FALSE\n        ccw TRUE\n")
        if first:
            out.append("        coord DEF Coords Coordinate { point [\n")
            out.append(points(anim.positions[frames[0]], "          "))
            out.append("        ] }\n        texCoord DEF UV TextureCoordinate { point [\n")
            out.append(points(anim.topology.uv, "          "))
            out.append("        ] }\n")
            first = False
        else:
            out.append("        coord USE Coords\n        texCoord USE UV\n")
        out.append("        coordIndex [\n")
        out.append(face_indices(tris, "          "))
        out.append("        ]\n      }\n    }\n")
    out.append("  ]\n}\n")
    if len(frames) > 1:
        times = np.asarray(anim.times[frames], np.float64)
        span = max(float(times[-1] - times[0]), 1e-9)
        keys = (times - times[0]) / span
        out.append(f"DEF Clock TimeSensor {{ cycleInterval {span!r} loop TRUE }}\n")
        out.append("DEF Motion CoordinateInterpolator {\n  key [\n")
        out.append("".join(f"    {k:.9f},\n" for k in keys))
        out.append("  ]\n  keyValue [\n")
        out.append(points(anim.positions[frames].reshape(-1, 3), "    "))
        out.append("  ]\n}\n")
        out.append("ROUTE Clock.fraction_changed TO Motion.set_fraction\n")
        out.append("ROUTE Motion.value_changed TO Coords.set_point\n")
    return "".join(out)


def write_wrl(path: str | Path, anim: Animation, frames: list[int] | None = None) -> None:
    """Write a VRML97 file of the chosen frames (default: all, animated)."""
    chosen = anim.frame_list(frames)
    with atomic_file(path, "w") as fh:
        fh.write(vrml_text(anim, chosen))
