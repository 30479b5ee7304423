"""Generic CAD DXF: closed contours (polylines with bulges, LINE/ARC chains, circles, ellipses,
splines) become pieces; contours nested inside another become its holes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.dxf_common import (
    CURVE_TYPES,
    INSUNITS,
    Curve,
    OpenChain,
    chain_curves,
    check_net_area,
    clean_loop,
    counter_clockwise,
    distance_to_loop,
    drop_duplicate_loops,
    flatten,
    nest,
    point_in_polygon,
    unit_scale,
)
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.validate import check_outline


def file_units(doc, path: str | Path, units: str | None) -> str:
    """`units` if given, else the unit named by $INSUNITS; PatternError when neither is known."""
    if units is not None:
        unit_scale(units, path)
        return units.strip().lower()
    code = doc.header.get("$INSUNITS", 0)
    if code in INSUNITS:
        return INSUNITS[code]
    raise PatternError(
        f"the file does not state its units ($INSUNITS = {code}); pass --units mm|cm|m|inch|ft",
        path=path,
    )


MAX_BLOCK_DEPTH = 16  # block references inside block references, at most
MAX_ENTITIES = 50_000  # curve entities after expanding block references, at most
MAX_LOOPS = 10_000  # closed contours, at most


def expanded_curves(doc, layout, path: str | Path) -> int:
    """How many curve entities the layout holds once its block references are expanded, counted
    from the block definitions before expanding anything; PatternError for a block that inserts
    itself (directly or through others) or nesting deeper than MAX_BLOCK_DEPTH."""
    memo: dict[str, int] = {}

    def count(entities, inside: tuple[str, ...]) -> int:
        total = 0
        for e in entities:
            kind = e.dxftype()
            if kind in CURVE_TYPES:
                total += 1
            elif kind == "INSERT":
                name = str(e.dxf.get("name", ""))
                if name in inside:
                    chain = " -> ".join((*inside[inside.index(name):], name))
                    raise PatternError(f"recursive block reference: {chain}", path=path)
                if len(inside) >= MAX_BLOCK_DEPTH:
                    raise PatternError(f"block references nested deeper than {MAX_BLOCK_DEPTH} ({name})",
                                       path=path)
                if name not in memo:
                    block = doc.blocks.get(name)
                    memo[name] = 0 if block is None else count(block, (*inside, name))
                total += memo[name]
            if total > MAX_ENTITIES:
                break
        return total

    return count(layout, ())


def curve_entities(entities, depth: int = 0):
    """The curve entities among `entities`, block references expanded into their placed content
    (check their number first with `expanded_curves`)."""
    for e in entities:
        if e.dxftype() == "INSERT" and depth < MAX_BLOCK_DEPTH:
            yield from curve_entities(e.virtual_entities(), depth + 1)
        elif e.dxftype() in CURVE_TYPES:
            yield e


def read_generic(doc, path: str | Path, *, units: str | None, chord_tolerance: float) -> Pattern:
    """Pieces from every closed contour of the model space, lengths in metres, grain +y."""
    unit = file_units(doc, path, units)
    scale = unit_scale(unit, path)
    curves: list[Curve] = []
    try:
        found = expanded_curves(doc, doc.modelspace(), path)
        if found > MAX_ENTITIES:
            raise PatternError(f"more than {MAX_ENTITIES} curves (after expanding block references)")
        for e in curve_entities(doc.modelspace()):
            curves.append(flatten(e, scale, chord_tolerance))
    except PatternError as exc:
        raise PatternError(exc.problem, path=path, item=exc.item) from None
    except Exception as exc:  # ezdxf failing to expand a damaged block reference
        raise PatternError(f"cannot expand a block reference ({exc})", path=path) from None
    if not curves:
        raise PatternError(
            "no curves (LINE, ARC, CIRCLE, ELLIPSE, SPLINE, POLYLINE) in the model space", path=path
        )
    loops, chains = chain_curves(curves, chord_tolerance, path)
    if len(loops) > MAX_LOOPS:
        raise PatternError(f"{len(loops)} closed contours, more than {MAX_LOOPS}", path=path)
    groups = nest(drop_duplicate_loops(loops, chord_tolerance, path), chord_tolerance)
    marks = host_open_chains(groups, chains, chord_tolerance)
    names = piece_names(groups, texts(doc.modelspace(), scale), Path(path).stem)
    pattern = Pattern(source=str(path), units=unit)
    for k, ((outline, holes), name) in enumerate(zip(groups, names, strict=True)):
        outline = counter_clockwise(clean_loop(outline, chord_tolerance / 2)[0])
        check_outline(name, outline, path)
        for h in holes:
            check_outline(f"{name} hole", h, path)
        check_net_area(name, outline, holes, path)
        pattern.add(
            Piece(
                name=name,
                outline=outline,
                holes=tuple(counter_clockwise(h) for h in holes),
                internal_lines=tuple(c.points for c in marks[k]),
                internal_line_names=tuple("" if c.layer == "0" else c.layer for c in marks[k]),
            )
        )
    return pattern


def texts(layout, scale: float) -> list[tuple[np.ndarray, str]]:
    """(insertion point in metres, one-line text) of the TEXT and MTEXT entities of a layout."""
    out = []
    for e in layout.query("TEXT MTEXT"):
        text = e.plain_text() if e.dxftype() == "MTEXT" else e.dxf.get("text", "")
        line = " ".join(str(text).split())
        if line:
            out.append((np.array([e.dxf.insert.x, e.dxf.insert.y]) * scale, line))
    return out


def piece_names(groups, labels: list[tuple[np.ndarray, str]], stem: str) -> list[str]:
    """A piece is named by the one text placed inside it (not in a hole) when that text is unique;
    otherwise `<stem>`, or `<stem>_<k>` by decreasing area when there are several pieces."""
    inside = [
        [
            t
            for q, t in labels
            if point_in_polygon(q, outline) and not any(point_in_polygon(q, h) for h in holes)
        ]
        for outline, holes in groups
    ]
    found = [own[0] if len(own) == 1 else None for own in inside]
    names = []
    for k, name in enumerate(found):
        if name is None or found.count(name) > 1:
            name = stem if len(groups) == 1 else f"{stem}_{k + 1}"
        names.append(name)
    return names


def host_open_chains(
    groups: list[tuple[np.ndarray, list[np.ndarray]]], chains: list[OpenChain], tol: float = 0.0
) -> list[list[OpenChain]]:
    """Per piece, the open chains lying wholly inside it or on its outline within `tol` (drawn marks:
    grain arrows, darts, labels' underlines, fold lines); a chain inside no piece is an open boundary
    and raises its error."""

    def inside(q: np.ndarray, loop: np.ndarray) -> bool:
        return point_in_polygon(q, loop) or distance_to_loop(q, loop) <= tol

    def in_hole(q: np.ndarray, hole: np.ndarray) -> bool:
        return point_in_polygon(q, hole) and distance_to_loop(q, hole) > tol

    marks: list[list[OpenChain]] = [[] for _ in groups]
    for chain in chains:
        host = next(
            (
                k
                for k, (outline, holes) in enumerate(groups)
                if all(inside(q, outline) for q in chain.points)
                and not any(in_hole(q, h) for h in holes for q in chain.points)
            ),
            None,
        )
        if host is None:
            raise chain.error
        marks[host].append(chain)
    return marks
