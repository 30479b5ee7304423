"""Piece operations on a pattern and its seams: copy, mirror, delete, rename (unfold: `unfold.py`),
and replaying a project's recorded operations."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.seams import BoundaryRange, Seam


def _with_pieces(pattern: Pattern, pieces: list[Piece]) -> Pattern:
    names = [p.name for p in pieces]
    if "" in names:
        raise PatternError("a piece name cannot be empty")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise PatternError("a piece of this name exists already", item=dup[0])
    return Pattern(pieces, pattern.source, pattern.units)


def copy_piece(pattern: Pattern, name: str, new_name: str) -> Pattern:
    """The pattern with a copy of piece `name` called `new_name` appended (seams are not copied)."""
    return _with_pieces(pattern, [*pattern.pieces, pattern.piece(name).with_(name=new_name)])


def split_edge(pattern: Pattern, name: str, index: int, fraction: float) -> Pattern:
    """The pattern with a new outline vertex index + 1 on piece `name`'s edge from vertex `index` to
    the next, `fraction` (0..1) of the way; later vertices move up one, the new one is a corner."""
    piece = pattern.piece(name)
    n = len(piece.outline)
    if not 0 <= index < n:
        raise PatternError(f"split at vertex {index}: the outline has vertices 0..{n - 1}", item=name)
    a, b = piece.outline[index], piece.outline[(index + 1) % n]
    outline = np.insert(piece.outline, index + 1, a + fraction * (b - a), axis=0)

    def moved(old: tuple[int, ...]) -> tuple[int, ...]:
        return tuple(i + 1 if i > index else i for i in old)

    split = piece.with_(outline=outline, corners=tuple(sorted({*moved(piece.corners), index + 1})),
                        belt_points=moved(piece.belt_points))
    return _with_pieces(pattern, [split if p.name == name else p for p in pattern.pieces])


def mirror_axis(piece: Piece, about: str) -> tuple[np.ndarray, np.ndarray]:
    """A point on, and the unit direction of, the line to mirror about: 'grain' or 'mirror'.

    'grain' uses the grain line if the piece has one, else the grain direction through the centroid.
    """
    if about == "mirror":
        if piece.mirror_line is None:
            raise PatternError("piece has no mirror line", item=piece.name)
        line = np.asarray(piece.mirror_line, dtype=float)
    elif about == "grain":
        if piece.grain_line is not None:
            line = np.asarray(piece.grain_line, dtype=float)
        else:
            c = piece.outline.mean(axis=0)
            line = np.array([c, c + np.asarray(piece.grain)])
    else:
        raise PatternError(f"mirror about {about!r}: use 'grain' or 'mirror'", item=piece.name)
    d = line[1] - line[0]
    length = float(np.linalg.norm(d))
    if length == 0.0:
        raise PatternError(f"the {about} line has zero length", item=piece.name)
    return line[0], d / length


def _reflect(points: np.ndarray, origin: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Reflection of points across the line origin + s d (d unit): p' = 2 (o + ((p-o).d) d) - p."""
    p = np.asarray(points, dtype=float)
    rel = p - origin
    return origin + 2.0 * (rel @ d)[..., None] * d - rel


def mirror_index(i: int, n: int) -> int:
    """Outline index after mirroring: the reversed loop keeps vertex 0 first, so i -> -i mod n."""
    return (-i) % n


def mirrored(piece: Piece, about: str = "grain", name: str | None = None) -> Piece:
    """The piece reflected about its grain or mirror line, outline re-oriented CCW (vertex 0 kept)."""
    o, d = mirror_axis(piece, about)
    n = len(piece.outline)
    order = [mirror_index(i, n) for i in range(n)]
    flip = _reflect(piece.outline, o, d)[order]
    grain = _reflect(np.asarray(piece.grain), np.zeros(2), d)

    def opt(line: np.ndarray | None) -> np.ndarray | None:
        return None if line is None else _reflect(line, o, d)

    return piece.with_(
        name=piece.name if name is None else name,
        outline=flip,
        holes=tuple(_reflect(h, o, d)[::-1] for h in piece.holes),
        grain=(float(grain[0]), float(grain[1])),
        notches=_reflect(piece.notches, o, d),
        drill_holes=_reflect(piece.drill_holes, o, d),
        internal_lines=tuple(_reflect(line, o, d) for line in piece.internal_lines),
        mirror_line=opt(piece.mirror_line),
        grain_line=opt(piece.grain_line),
        corners=tuple(sorted(mirror_index(i, n) for i in piece.corners)),
        belt_points=tuple(sorted(mirror_index(i, n) for i in piece.belt_points)),
    )


def mirror_piece(
    pattern: Pattern, seams: list[Seam], name: str, about: str = "grain", new_name: str | None = None
) -> tuple[Pattern, list[Seam]]:
    """Mirror piece `name`: into a new piece `new_name` (seams untouched), or in place when
    `new_name` is None (its seams renumbered and their walking direction reversed)."""
    piece = pattern.piece(name)
    flip = mirrored(piece, about, new_name)
    if new_name is not None:
        return _with_pieces(pattern, [*pattern.pieces, flip]), list(seams)
    n = len(piece.outline)

    def fix(r: BoundaryRange) -> BoundaryRange:
        if r.piece != name:
            return r
        return replace(r, start=mirror_index(r.start, n), end=mirror_index(r.end, n), direction=-r.direction)

    pieces = [flip if p.name == name else p for p in pattern.pieces]
    return _with_pieces(pattern, pieces), [replace(s, a=fix(s.a), b=fix(s.b)) for s in seams]


def delete_piece(pattern: Pattern, seams: list[Seam], name: str) -> tuple[Pattern, list[Seam]]:
    """The pattern without piece `name`, and the seams that do not touch it."""
    pattern.piece(name)
    kept = [s for s in seams if name not in (s.a.piece, s.b.piece)]
    return _with_pieces(pattern, [p for p in pattern.pieces if p.name != name]), kept


def rename_piece(pattern: Pattern, seams: list[Seam], name: str, new_name: str) -> tuple[Pattern, list[Seam]]:
    """The pattern and seams with piece `name` called `new_name`."""
    pattern.piece(name)
    pieces = [p.with_(name=new_name) if p.name == name else p for p in pattern.pieces]

    def fix(r: BoundaryRange) -> BoundaryRange:
        return replace(r, piece=new_name) if r.piece == name else r

    return _with_pieces(pattern, pieces), [replace(s, a=fix(s.a), b=fix(s.b)) for s in seams]


def replay_operations(pattern: Pattern, seams: list[Seam], operations) -> tuple[Pattern, list[Seam]]:
    """Apply recorded operations (`project.Operation`s: op, piece, new, about, line, fold) in order,
    e.g. to a fresh import of a project's source; an unfold uses its recorded fold end points."""
    from efabric.patterns.unfold import unfold_pieces

    operations = list(operations)
    k = 0
    while k < len(operations):
        op = operations[k]
        k += 1
        if op.op == "copy":
            pattern = copy_piece(pattern, op.piece, op.new)
        elif op.op == "mirror":
            pattern, seams = mirror_piece(pattern, seams, op.piece, op.about or "grain", op.new or None)
        elif op.op == "delete":
            pattern, seams = delete_piece(pattern, seams, op.piece)
        elif op.op == "rename":
            pattern, seams = rename_piece(pattern, seams, op.piece, op.new)
        elif op.op == "unfold":  # with the pieces unfolded in the same step, recorded next to it
            group = [op]
            while k < len(operations) and operations[k].op == "unfold" and operations[k].piece in op.together:
                group.append(operations[k])
                k += 1
            points = {o.piece: np.array(o.fold, dtype=float) for o in group if o.fold is not None}
            names = [o.piece for o in group]
            pattern, seams, _ = unfold_pieces(pattern, seams, names, op.line or "mirror", points)
        else:
            raise PatternError(f"unknown operation {op.op!r}", item=op.piece)
    return pattern, seams
