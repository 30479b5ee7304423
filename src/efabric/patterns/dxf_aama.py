"""ASTM D6673 / AAMA DXF (Gerber AccuMark, CLO, ...): one BLOCK per piece and size, numbered layers.

Layers read: 1 boundary (open pieces are chained), 2 turn points (-> corners), 4 and 80-83 notches,
6 mirror line, 7 grain line, 8 internal lines (a layer-8 TEXT at a line's end names it), 11 cut-outs
(-> holes), 13 drill holes.
Layers 3 (curve points), 5 (grade reference), 14 (sew lines), 15 and 84-87 are not needed and skipped.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.dxf_common import (
    CURVE_TYPES,
    MAX_COORDINATE_M,
    UNIT_SCALE,
    Curve,
    chain_junctions,
    chain_loops,
    check_net_area,
    clean_loop,
    counter_clockwise,
    drop_duplicate_loops,
    flatten,
    layer_of,
    nest,
    snap_indices,
    unit_scale,
)
from efabric.patterns.dxf_generic import file_units
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.validate import check_outline

AAMA_UNITS = {"metric": "mm", "english": "inch"}
NOTCH_LAYERS = {"4", "80", "81", "82", "83"}
_GRADE_RULE = re.compile(r"^\s*#\s*\d*\s*$")
_KEY_VALUE = re.compile(r"^\s*([A-Za-z][A-Za-z _/]*?)\s*:\s*(.*?)\s*$")


def text_fields(entities) -> dict[str, str]:
    """`Key: value` TEXT entities as {normalised key: value}; the first occurrence of a key wins."""
    out: dict[str, str] = {}
    for e in entities:
        if e.dxftype() != "TEXT":
            continue
        m = _KEY_VALUE.match(str(e.dxf.get("text", "")))
        if m:
            out.setdefault(m.group(1).lower().replace("_", " "), m.group(2))
    return out


@dataclass
class PieceBlock:
    """A block holding one piece in one size."""

    block: object
    name: str
    size: str
    texts: dict[str, str] = field(default_factory=dict)


def piece_blocks(doc) -> list[PieceBlock]:
    """Blocks that carry a piece (a `Piece Name:` text or a layer-1 boundary), in file order."""
    out = []
    for block in doc.blocks:
        if block.name.startswith("*"):
            continue
        texts = text_fields(block)
        if "piece name" not in texts and not any(layer_of(e) == "1" and e.dxftype() != "TEXT" for e in block):
            continue
        base, _, suffix = block.name.rpartition("_")
        name = texts.get("piece name") or base or block.name
        size = texts["size"] if "size" in texts else (suffix if base else "")
        out.append(PieceBlock(block, name, size, texts))
    return out


def is_aama(doc) -> bool:
    """Whether the file follows AAMA/ASTM: a block with a `Piece Name:` text."""
    return any("piece name" in text_fields(b) for b in doc.blocks if not b.name.startswith("*"))


def sizes_of(blocks: list[PieceBlock]) -> list[str]:
    """Distinct sizes in file order."""
    return list(dict.fromkeys(b.size for b in blocks))


def choose_size(blocks: list[PieceBlock], style: dict[str, str], size: str | None, path) -> str:
    """The requested size, else the `Sample Size:` of the style text, else the first size in the file."""
    sizes = sizes_of(blocks)
    if size is not None:
        if size not in sizes:
            raise PatternError(f"no size {size!r} (sizes: {', '.join(sizes)})", path=path)
        return size
    sample = style.get("sample size")
    return sample if sample in sizes else sizes[0]


def aama_units(doc, style: dict[str, str], path, units: str | None) -> str:
    """Unit name from `units`, else the `Units: METRIC|ENGLISH` text (mm / inch), else $INSUNITS."""
    if units is not None:
        unit_scale(units, path)
        return units.strip().lower()
    text = style.get("units")
    if text is not None:
        if text.strip().lower() in AAMA_UNITS:
            return AAMA_UNITS[text.strip().lower()]
        if text.strip().lower() in UNIT_SCALE:
            return text.strip().lower()
        raise PatternError(f"unknown units {text!r} in the `Units:` text; pass --units", path=path)
    return file_units(doc, path, None)


def _quantity(text: str | None) -> int:
    """`2` (AAMA) or `1,1` (ASTM: pieces as drawn, mirrored pieces) -> total count; absent -> 1."""
    counts = [int(n) for n in re.findall(r"\d+", text or "")]
    return sum(counts) if counts else 1


def _points(block, layers: set[str], scale: float) -> np.ndarray:
    pts = np.array([
        (e.dxf.location.x, e.dxf.location.y)
        for e in block
        if e.dxftype() == "POINT" and layer_of(e) in layers
    ], dtype=float).reshape(-1, 2) * scale
    if not np.all(np.isfinite(pts)) or np.abs(pts).max(initial=0.0) > MAX_COORDINATE_M:
        raise PatternError(f"a POINT on layer {'/'.join(sorted(layers))} has a non-finite or far-off"
                           " location", item=f"block {block.name}")
    return pts


def _curves(block, layer: str, scale: float, tol: float, path, item: str) -> list[Curve]:
    out = []
    for e in block:
        if layer_of(e) == layer and e.dxftype() in CURVE_TYPES:
            try:
                out.append(flatten(e, scale, tol))
            except PatternError as exc:
                raise PatternError(exc.problem, path=path, item=f"{item}: {exc.item}") from None
    return out


def _with_points(points: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """`points` plus those of `extra` not already among them (within 1 um)."""
    new = [q for q in extra if len(points) == 0 or np.hypot(*(points - q).T).min() > 1e-6]
    return np.vstack([points, *new]) if new else points


def _drawn(curve: Curve) -> np.ndarray:
    """A curve's points as drawn: a closed one ends where it starts."""
    return np.vstack([curve.points, curve.points[:1]]) if curve.closed else curve.points


def _line(curves: list[Curve]) -> np.ndarray | None:
    """The first line of a layer as (2, 2) start/end, or None."""
    return None if not curves else curves[0].points[[0, -1]].copy()


def _line_names(block, lines: list[Curve], scale: float, tol: float) -> tuple[str, ...]:
    """Per internal line, the layer-8 TEXT placed at its start (else at its end), or "".

    Gerber AccuMark writes an internal line's label this way (`B`, `NM`, ...); a user's `FOLD` too.
    Grade-rule numbers (`# 5`) are not names.
    """
    labels = [
        (np.array([e.dxf.insert.x, e.dxf.insert.y]) * scale, " ".join(str(e.dxf.get("text", "")).split()))
        for e in block
        if e.dxftype() == "TEXT" and layer_of(e) == "8" and not _GRADE_RULE.match(str(e.dxf.get("text", "")))
    ]
    names = []
    for line in lines:
        name = ""
        for end in (line.points[0], line.points[-1]):
            name = next((t for q, t in labels if t and np.hypot(*(q - end)) <= tol), "")
            if name:
                break
        names.append(name)
    return tuple(names)


def read_piece(pb: PieceBlock, sample: PieceBlock | None, scale: float, tol: float, path) -> Piece:
    """One piece from its block; Quantity/Category/Annotation missing there come from the sample size."""
    label = f"{pb.name} (block {pb.block.name})"
    boundary = _curves(pb.block, "1", scale, tol, path, label)
    if not boundary:
        raise PatternError("no boundary on layer 1", path=path, item=label)
    loops = drop_duplicate_loops(chain_loops(boundary, tol, path, item=label), tol, path, label)
    groups = nest(loops, tol)
    if len(groups) != 1:
        raise PatternError(
            f"{len(groups)} separate boundaries on layer 1, expected one", path=path, item=label
        )
    outline, holes = groups[0]
    cut_outs = _curves(pb.block, "11", scale, tol, path, label)
    holes = holes + (chain_loops(cut_outs, tol, path, item=label) if cut_outs else [])
    holes = drop_duplicate_loops(holes, tol, path, f"{label} cut-outs") if len(holes) > 1 else holes
    outline, slits = clean_loop(outline, tol / 2)
    outline = counter_clockwise(outline)
    check_outline(pb.name, outline, path)
    for h in holes:
        check_outline(f"{pb.name} cut-out", h, path)
    check_net_area(pb.name, outline, holes, path)
    corners = set(snap_indices(outline, _points(pb.block, {"2"}, scale), tol / 2))
    corners |= set(chain_junctions(boundary, outline, tol / 2))
    grain_line = _line(_curves(pb.block, "7", scale, tol, path, label))
    if grain_line is None or np.allclose(grain_line[0], grain_line[1]):
        warnings.warn(f"{path}: {label}: no grain line on layer 7; grain set to +y", stacklevel=4)
        grain, grain_line = (0.0, 1.0), None
    else:
        grain = tuple(grain_line[1] - grain_line[0])
    texts = {**(sample.texts if sample else {}), **pb.texts}
    lines = _curves(pb.block, "8", scale, tol, path, label)
    return Piece(
        name=pb.name,
        outline=outline,
        holes=tuple(counter_clockwise(h) for h in holes),
        grain=grain,
        notches=_with_points(_points(pb.block, NOTCH_LAYERS, scale), slits),
        drill_holes=_points(pb.block, {"13"}, scale),
        internal_lines=tuple(_drawn(c) for c in lines),
        internal_line_names=_line_names(pb.block, lines, scale, tol),
        mirror_line=_line(_curves(pb.block, "6", scale, tol, path, label)),
        grain_line=grain_line,
        corners=tuple(sorted(corners)),
        quantity=_quantity(texts.get("quantity")),
        size=pb.size,
        category=texts.get("category", ""),
        annotation=texts.get("annotation", ""),
    )


def read_aama(
    doc, path: str | Path, *, units: str | None, size: str | None, chord_tolerance: float
) -> Pattern:
    """The pieces of one size (default: the sample size) of an AAMA/ASTM file, in metres."""
    style = text_fields(doc.modelspace())
    blocks = piece_blocks(doc)
    chosen = choose_size(blocks, style, size, path)
    sample_size = style.get("sample size")
    samples = {b.name: b for b in blocks if b.size == sample_size}
    unit = aama_units(doc, style, path, units)
    scale = unit_scale(unit, path)
    pattern = Pattern(source=str(path), units=unit)
    for pb in blocks:
        if pb.size != chosen:
            continue
        piece = read_piece(pb, samples.get(pb.name), scale, chord_tolerance, path)
        if piece.name in pattern.names():
            raise PatternError(f"two blocks of size {chosen!r} for this piece", path=path, item=piece.name)
        pattern.add(piece)
    return pattern
