"""AAMA-style DXF writer (R12, millimetres): one block per piece, read back exactly by `read_dxf`."""

from __future__ import annotations

import logging
import re
from contextlib import contextmanager
from pathlib import Path

import ezdxf
import numpy as np

from efabric.errors import PatternError
from efabric.files import atomic_path
from efabric.patterns.pieces import Pattern, Piece

MM = 1e3  # file units per metre: the writer always uses `Units: METRIC`


def _grain_line(piece: Piece) -> np.ndarray:
    """The piece's grain line if it points along its grain, else one through the centroid, half as
    long as the piece is tall along the grain."""
    g = np.array(piece.grain)
    if piece.grain_line is not None:
        d = piece.grain_line[1] - piece.grain_line[0]
        if np.linalg.norm(d) > 0 and np.allclose(d / np.linalg.norm(d), g, atol=1e-12):
            return piece.grain_line
    c = piece.outline.mean(axis=0)
    half = 0.25 * float(np.ptp(piece.outline @ g))
    return np.array([c - half * g, c + half * g])


def block_names(pattern: Pattern) -> list[str]:
    """`<name>_<size>` per piece, with characters DXF forbids in table names (and a leading `*`,
    which marks anonymous blocks) replaced by `_`, made unique ignoring case as DXF tables do.
    The reader takes piece names from the `Piece Name:` text, so nothing is lost."""
    names: list[str] = []
    for piece in pattern.pieces:
        base = f"{piece.name}_{piece.size}" if piece.size else piece.name
        base = re.sub(r'[<>/\\":;?*|=`]', "_", base)
        name, k = base, 1
        while name.lower() in {n.lower() for n in names}:
            k += 1
            name = f"{base}~{k}"
        names.append(name)
    return names


def _add_piece(doc, piece: Piece, block_name: str) -> None:
    block = doc.blocks.new(name=block_name)
    xy = [tuple(p) for p in piece.outline * MM]
    block.add_polyline2d(xy, close=True, dxfattribs={"layer": "1"})
    for i in piece.corners:
        block.add_point(xy[i], dxfattribs={"layer": "2"})
    for n in piece.notches * MM:
        block.add_point(tuple(n), dxfattribs={"layer": "4"})
    if piece.mirror_line is not None:
        a, b = piece.mirror_line * MM
        block.add_line(tuple(a), tuple(b), dxfattribs={"layer": "6"})
    a, b = _grain_line(piece) * MM
    block.add_line(tuple(a), tuple(b), dxfattribs={"layer": "7"})
    for line in piece.internal_lines:
        block.add_polyline2d([tuple(p) for p in line * MM], dxfattribs={"layer": "8"})
    for hole in piece.holes:
        block.add_polyline2d([tuple(p) for p in hole * MM], close=True, dxfattribs={"layer": "11"})
    for d in piece.drill_holes * MM:
        block.add_point(tuple(d), dxfattribs={"layer": "13"})
    texts = [f"Piece Name: {piece.name}", f"Quantity: {piece.quantity}", f"Size: {piece.size}"]
    texts += [f"Category: {piece.category}"] * bool(piece.category)
    texts += [f"Annotation: {piece.annotation}"] * bool(piece.annotation)
    x0, y0 = piece.outline.mean(axis=0) * MM
    for k, t in enumerate(texts):
        block.add_text(t, dxfattribs={"layer": "1", "height": 5.0, "insert": (x0, y0 - 8.0 * k)})


@contextmanager
def _reproducible():
    """ezdxf's fixed time stamps and GUIDs (the same pattern always gives the same bytes), and quiet
    about R12 having no $INSUNITS (expected: the units are in the `Units:` text)."""
    log = logging.getLogger("ezdxf")
    level, fixed = log.level, ezdxf.options.write_fixed_meta_data_for_testing
    log.setLevel(logging.ERROR)
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = fixed
        log.setLevel(level)


def _save(doc, path: Path) -> None:
    """Save atomically: a temporary file beside the target, then a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        doc.saveas(tmp)


def write_aama_dxf(pattern: Pattern, path: str | Path, *, style: str | None = None) -> Path:
    """Write `pattern` as an AAMA DXF (layers 1 boundary, 2 corners, 4 notches, 6 mirror, 7 grain,
    8 internal lines, 11 cut-outs, 13 drill holes; texts; `Units: METRIC` = mm). Written atomically."""
    path = Path(path)
    if not pattern.pieces:
        raise PatternError("nothing to write: the pattern has no pieces", path=path)
    for piece in pattern.pieces:
        if "\n" in piece.name or not piece.name.strip():
            raise PatternError("piece names must be one non-blank line", path=path, item=piece.name)
    sizes = sorted({p.size for p in pattern.pieces})
    if len(sizes) > 1:
        raise PatternError(
            f"pieces of several sizes ({', '.join(sizes)}); write one size per file", path=path
        )
    with _reproducible():
        doc = ezdxf.new("R12", units=4)
        _fill(doc, pattern, path, style)
        _save(doc, path)
    return path


def _fill(doc, pattern: Pattern, path: Path, style: str | None) -> None:
    for layer in ("1", "2", "4", "6", "7", "8", "11", "13"):
        if layer not in doc.layers:
            doc.layers.add(layer)
    msp = doc.modelspace()
    style_texts = [
        f"Style Name: {style or path.stem}",
        "Author: efabric",
        f"Sample Size: {pattern.pieces[0].size}",
        "Units: METRIC",
    ]
    for k, t in enumerate(style_texts):
        msp.add_text(t, dxfattribs={"layer": "1", "height": 5.0, "insert": (0.0, -10.0 * k)})
    for piece, name in zip(pattern.pieces, block_names(pattern), strict=True):
        _add_piece(doc, piece, name)
        msp.add_blockref(name, (0.0, 0.0), dxfattribs={"layer": "1"})
