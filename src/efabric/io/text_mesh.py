"""Number blocks shared by the text exports (VRML97, Open Inventor, OBJ): one formatted line per row."""

from __future__ import annotations

import io

import numpy as np


def rows(values: np.ndarray, fmt: str, *, prefix: str = "", suffix: str = "") -> str:
    """One line per row of `values`: prefix, the items formatted with `fmt` (numpy.savetxt), suffix."""
    arr = np.asarray(values)
    if not len(arr):
        return ""
    buf = io.StringIO()
    np.savetxt(buf, arr.reshape(len(arr), -1), fmt=fmt, delimiter=" ", newline=f"{suffix}\n")
    text = buf.getvalue()
    return "".join(f"{prefix}{line}\n" for line in text.splitlines()) if prefix else text


def points(xyz: np.ndarray, indent: str) -> str:
    """VRML / Inventor MFVec body: `x y z,` per line, micrometre resolution."""
    return rows(xyz, "%.6f", prefix=indent, suffix=",")


def face_indices(triangles: np.ndarray, indent: str) -> str:
    """VRML / Inventor coordIndex body: `a, b, c, -1,` per triangle."""
    return rows(triangles, "%d,", prefix=indent, suffix=" -1,")


def piece_colour(p: int) -> tuple[float, float, float]:
    """The display colour of pattern piece p, shared by every export."""
    palette = ((0.80, 0.32, 0.30), (0.28, 0.45, 0.75), (0.35, 0.65, 0.40), (0.85, 0.70, 0.30),
               (0.60, 0.40, 0.70), (0.30, 0.65, 0.70))
    return palette[p % len(palette)]
