"""Seams between boundary ranges of two pieces, and belt/sleeve points."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece


@dataclass(frozen=True)
class BoundaryRange:
    """Outline vertices of `piece` from `start` to `end` inclusive.

    `direction` +1 walks with increasing index (wrapping past the last vertex), -1 against it.
    """

    piece: str
    start: int
    end: int
    direction: int = 1

    def indices(self, n_outline: int) -> list[int]:
        """The outline vertex indices of the range, in walking order."""
        out = [self.start % n_outline]
        while out[-1] != self.end % n_outline:
            out.append((out[-1] + self.direction) % n_outline)
        return out


@dataclass(frozen=True)
class Seam:
    """Vertex k of range `a` is sewn to vertex k of range `b`."""

    a: BoundaryRange
    b: BoundaryRange
    name: str = ""


def parse_range(text: str) -> BoundaryRange:
    """`PIECE:START-END` (increasing index) or `PIECE:START-END:rev` (decreasing) -> BoundaryRange."""
    direction = 1
    body = text
    if body.endswith(":rev"):
        direction, body = -1, body[: -len(":rev")]
    piece, _, span = body.rpartition(":")
    m = re.fullmatch(r"(\d+)-(\d+)", span)
    if not piece or m is None:
        raise PatternError(f"range {text!r} is not PIECE:START-END or PIECE:START-END:rev")
    return BoundaryRange(piece, int(m.group(1)), int(m.group(2)), direction)


def format_range(r: BoundaryRange) -> str:
    """`PIECE:START-END`, with `:rev` for a range walked by decreasing index (parse_range's notation)."""
    return f"{r.piece}:{r.start}-{r.end}{'' if r.direction > 0 else ':rev'}"


def range_points(piece: Piece, r: BoundaryRange) -> np.ndarray:
    """Outline points of a range in walking order, (k, 2) m."""
    return piece.outline[r.indices(len(piece.outline))]


def range_length(piece: Piece, r: BoundaryRange) -> float:
    """Arc length of a boundary range along the outline, m."""
    return float(np.linalg.norm(np.diff(range_points(piece, r), axis=0), axis=1).sum())


def range_edges(r: BoundaryRange, n: int) -> list[int]:
    """Outline edges (edge e joins vertex e to e+1) that a range walks along, in walking order."""
    idx = r.indices(n)
    return [min(i, j) if abs(i - j) == 1 else max(i, j) for i, j in zip(idx[:-1], idx[1:], strict=True)]


def remap_range(r: BoundaryRange, mapping: np.ndarray | dict[int, int]) -> BoundaryRange:
    """The range with its end indices mapped old -> new (`mapping[old]`)."""
    return replace(r, start=int(mapping[r.start]), end=int(mapping[r.end]))


def remap_seams(seams: list[Seam], piece: str, mapping: np.ndarray | dict[int, int]) -> list[Seam]:
    """Seams with every range on `piece` renumbered through `mapping[old] -> new`."""

    def fix(r: BoundaryRange) -> BoundaryRange:
        return remap_range(r, mapping) if r.piece == piece else r

    return [replace(s, a=fix(s.a), b=fix(s.b)) for s in seams]


def insert_points(piece: Piece, per_edge: np.ndarray) -> tuple[Piece, np.ndarray]:
    """Insert `per_edge[e]` evenly spaced points on outline edge e (vertex e to e+1).

    Returns the new piece (corners and belt points renumbered) and the map old index -> new index.
    """
    p = piece.outline
    n = len(p)
    per_edge = np.asarray(per_edge, dtype=int)
    mapping = np.concatenate([[0], np.cumsum(per_edge + 1)[:-1]]).astype(int)
    chunks = []
    for e in range(n):
        t = np.arange(per_edge[e] + 1)[:, None] / (per_edge[e] + 1)
        chunks.append(p[e] + t * (p[(e + 1) % n] - p[e]))
        chunks[-1][0] = p[e]
    new = piece.with_(
        outline=np.concatenate(chunks),
        corners=tuple(int(mapping[i]) for i in piece.corners),
        belt_points=tuple(int(mapping[i]) for i in piece.belt_points),
    )
    return new, mapping


def _inserts_for(piece: Piece, r: BoundaryRange, extra: int) -> np.ndarray:
    """Per-edge insertion counts that add `extra` vertices to a range, always splitting the longest gap."""
    n = len(piece.outline)
    idx = r.indices(n)
    if len(idx) < 2:
        raise PatternError(f"range {r.start}-{r.end} is one vertex and cannot be resampled", item=r.piece)
    edges = np.array(range_edges(r, n))
    lengths = np.linalg.norm(np.diff(piece.outline[idx], axis=0), axis=1)
    counts = np.zeros(len(edges), dtype=int)
    for _ in range(extra):
        counts[np.argmax(lengths / (counts + 1))] += 1
    per_edge = np.zeros(n, dtype=int)
    per_edge[edges] = counts
    return per_edge


def resample_seam(pattern: Pattern, seams: list[Seam], index: int) -> tuple[Pattern, list[Seam]]:
    """Give both ranges of seam `index` the same vertex count by inserting points on the shorter one.

    New points split the range's longest gaps evenly; every seam on that piece is renumbered.
    """
    seam = seams[index]
    pieces = {r.piece: pattern.piece(r.piece) for r in (seam.a, seam.b)}
    na = len(seam.a.indices(len(pieces[seam.a.piece].outline)))
    nb = len(seam.b.indices(len(pieces[seam.b.piece].outline)))
    if na == nb:
        return pattern, list(seams)
    short = seam.a if na < nb else seam.b
    source = pieces[short.piece]
    piece, mapping = insert_points(source, _inserts_for(source, short, abs(na - nb)))
    new_pattern = Pattern(
        [piece if p.name == short.piece else p for p in pattern.pieces], pattern.source, pattern.units
    )
    return new_pattern, remap_seams(seams, short.piece, mapping)


def set_belt_points(pattern: Pattern, piece: str, indices: tuple[int, ...]) -> Pattern:
    """The pattern with `piece`'s belt/sleeve points (outline vertices held on the avatar) replaced."""
    target = pattern.piece(piece)
    n = len(target.outline)
    bad = [i for i in indices if not 0 <= i < n]
    if bad:
        raise PatternError(f"belt points {bad} are outside the outline (0..{n - 1})", item=piece)
    new = target.with_(belt_points=tuple(sorted(set(int(i) for i in indices))))
    return Pattern([new if p.name == piece else p for p in pattern.pieces], pattern.source, pattern.units)


@dataclass(frozen=True)
class SeamProblem:
    """One finding of `check_seams`: kind is missing, range, direction, count, overlap, length or belt."""

    seam: str
    kind: str
    message: str


def seam_label(seams: list[Seam], k: int) -> str:
    """A seam's name, or `#k` for an unnamed one."""
    return seams[k].name or f"#{k}"


def _range_problems(pattern: Pattern, side: str, r: BoundaryRange) -> list[tuple[str, str]]:
    """(kind, message) for a range naming a missing piece, vertices out of range or a bad direction."""
    if r.piece not in pattern.names():
        return [("missing", f"{side}: no piece named {r.piece!r}")]
    n = len(pattern.piece(r.piece).outline)
    found = []
    if not (0 <= r.start < n and 0 <= r.end < n):
        found.append(("range", f"{side}: {r.piece}:{r.start}-{r.end} outside 0..{n - 1}"))
    if r.direction not in (1, -1):
        found.append(("direction", f"{side}: direction {r.direction} is not +1 or -1"))
    return found


def check_seams(pattern: Pattern, seams: list[Seam], length_tolerance: float = 0.02) -> list[SeamProblem]:
    """Problems with seams: missing pieces, out-of-range vertices, bad directions, unequal vertex
    counts, ranges sharing an outline edge, and lengths differing by more than `length_tolerance`
    (relative to the longer range)."""
    problems: list[SeamProblem] = []
    edges_used: dict[str, list[tuple[str, set[int]]]] = {}
    for k, seam in enumerate(seams):
        label = seam_label(seams, k)
        found = _range_problems(pattern, "a", seam.a) + _range_problems(pattern, "b", seam.b)
        problems += [SeamProblem(label, kind, message) for kind, message in found]
        if found:
            continue
        pa, pb = pattern.piece(seam.a.piece), pattern.piece(seam.b.piece)
        na, nb = len(seam.a.indices(len(pa.outline))), len(seam.b.indices(len(pb.outline)))
        if na != nb:
            problems.append(SeamProblem(label, "count", f"a has {na} vertices, b has {nb}"))
        la, lb = range_length(pa, seam.a), range_length(pb, seam.b)
        gap = abs(la - lb) / max(la, lb) if max(la, lb) > 0 else 0.0
        if gap > length_tolerance:
            message = f"a is {la:.4f} m, b is {lb:.4f} m ({gap:.1%} apart)"
            problems.append(SeamProblem(label, "length", message))
        for side, r, piece in (("a", seam.a, pa), ("b", seam.b, pb)):
            edges = set(range_edges(r, len(piece.outline)))
            for other, other_side, other_range, other_edges in edges_used.get(r.piece, []):
                if edges & other_edges:
                    where = "its own range" if other == label else f"seam {other}"
                    message = (f"range {side} {format_range(r)} shares outline edges of {r.piece} with "
                               f"{where} ({other_side} {format_range(other_range)}): one stretch of "
                               "boundary is sewn to one other layer only (delete or shorten one)")
                    problems.append(SeamProblem(label, "overlap", message))
            edges_used.setdefault(r.piece, []).append((label, side, r, edges))
    for piece in pattern.pieces:
        n = len(piece.outline)
        bad = [i for i in piece.belt_points if not 0 <= i < n]
        if bad:
            problems.append(SeamProblem("", "belt", f"{piece.name}: belt points {bad} outside 0..{n - 1}"))
    return problems
