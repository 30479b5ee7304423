"""Wavefront OBJ export: one file per frame with vertices, material-frame texture coordinates (vt,
metres) and one group per pattern piece."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from efabric.io.animation import Animation
from efabric.io.outputs import atomic_file, atomic_folder
from efabric.io.text_mesh import rows


def obj_text(anim: Animation, frame: int) -> str:
    """One frame as OBJ text (1-based indices, f v/vt)."""
    k = anim.frame_index(frame)
    out = [f"# efabric garment, frame {k}, t = {float(anim.times[k])!r} s; lengths in metres\n",
           rows(anim.positions[k], "%.6f", prefix="v "), rows(anim.topology.uv, "%.6f", prefix="vt ")]
    for _p, name, tris in anim.piece_triangles():
        out.append(f"g {name.replace(' ', '_')}\n")
        out.append(rows(np.repeat(tris + 1, 2, axis=1), "%d/%d %d/%d %d/%d", prefix="f "))
    return "".join(out)


def write_obj(path: str | Path, anim: Animation, frame: int) -> None:
    """Write one frame to an OBJ file."""
    with atomic_file(path, "w") as fh:
        fh.write(obj_text(anim, frame))


def write_obj_frames(folder: str | Path, anim: Animation, frames: list[int] | None = None) -> list[Path]:
    """Write frame_00000.obj, ... into `folder` (created or replaced whole)."""
    chosen = anim.frame_list(frames)
    with atomic_folder(folder) as tmp:
        for k in chosen:
            (tmp / f"frame_{k:05d}.obj").write_text(obj_text(anim, k), encoding="utf-8")
    return [Path(folder) / f"frame_{k:05d}.obj" for k in chosen]
