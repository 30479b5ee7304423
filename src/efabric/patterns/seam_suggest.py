"""Seams proposed from the pieces themselves: boundary stretches between corners whose lengths agree,
checked against the grain, the pieces' names and their notches, for a person to review and edit.

A *stretch* is the outline from one corner to the next (counter-clockwise). Two stretches are a
candidate when their lengths agree within `tolerance` (relative) or `abs_tolerance` (m), whichever
is larger. Every suggestion walks range a by increasing index and range b by decreasing index:
two counter-clockwise pieces sewn into one surface meet along edges walked in opposite directions.
Candidates are refused when

- both have a clear component along their pieces' grain and walk it in opposite senses (a side
  seam's hem end would meet the other's waist end);
- one runs along the grain and the other across it (a hem against a side), unless a piece is a
  sleeve (a sleeve cap runs across the sleeve's grain, the armhole along the body's);
- both run across the grain at the bottom of their pieces (front and back hems).

Stretches that continue each other on both pieces (the lower and upper part of a side seam) are
joined into one seam when the seam may run through the corner: the two pieces' interior angles at
it add up to nearly 360 degrees (they lie flat on either side). A seam on the armhole after the
side seam (angles adding to about 200 degrees) would close the armhole and is refused next to it.
Candidates are then taken best first, each stretch at most once; the score rewards agreeing
lengths, long stretches, front/back and sleeve/body pairs named as such, and agreeing notches, and
penalises seams of one piece with itself (unless the piece is a long band).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.regularise import signed_turning_angles
from efabric.patterns.seams import BoundaryRange, Seam, range_edges

TOLERANCE = 0.02  # relative length difference of a suggested seam's ranges
ABS_TOLERANCE = 0.005  # m: or this much, whichever is larger
MIN_LENGTH = 0.025  # m: a seam shorter than this is not suggested
FLAT_ANGLE = 300.0  # deg: a seam runs through a corner when the interior angles add up to this or more
RISE_TOLERANCE = 0.03  # m: the ends of a seam along the grain lie this close in height
BAND_ASPECT = 5.0  # a piece this many times longer than wide is a band (may be sewn to itself)

_FRONT = re.compile(r"(front|frnt|\bfr\b|fr$|vorder)", re.IGNORECASE)
_BACK = re.compile(r"(back|\bbk\b|bk$|bck|rueck|hinter)", re.IGNORECASE)
_SLEEVE = re.compile(r"(sleeve|\bsl\b|sl\d*$|sl\s|arm(?!hole))", re.IGNORECASE)
_LEG = re.compile(r"(leg|trouser|pant)", re.IGNORECASE)
_BAND = re.compile(r"(band|collar|cuff|\bco\b|co$|binding|facing)", re.IGNORECASE)


def piece_role(name: str) -> str:
    """'sleeve', 'band', 'leg', 'front', 'back' or '' from a piece name (common English and CAD
    abbreviations: FR, BK, SL, CO)."""
    squashed = name.replace("_", " ").replace("-", " ")
    words = squashed.split()
    last = words[-1] if words else ""
    for role, pattern in (("sleeve", _SLEEVE), ("band", _BAND), ("leg", _LEG), ("front", _FRONT),
                          ("back", _BACK)):
        if pattern.search(squashed) or pattern.search(last):
            return role
    return ""


@dataclass(frozen=True)
class Stretch:
    """Outline vertices `start` to `end` (counter-clockwise) of `piece` between two corners."""

    piece: str
    start: int
    end: int
    length: float
    along: float  # chord . grain / |chord|, walking start -> end
    across: float  # chord . (grain turned clockwise) / |chord|
    height: float  # mid-point along the grain, 0 bottom of the piece .. 1 top
    notches: tuple[float, ...]  # arc-length fractions of the notches on it, start -> end
    rise: tuple[float, float] = (0.0, 0.0)  # start and end above the piece's lowest point, m

    def range(self, direction: int = 1) -> BoundaryRange:
        if direction > 0:
            return BoundaryRange(self.piece, self.start, self.end, 1)
        return BoundaryRange(self.piece, self.end, self.start, -1)


@dataclass
class Suggestion:
    """A proposed seam with its score and the reasons for it."""

    seam: Seam
    score: float
    reasons: list[str] = field(default_factory=list)
    length_a: float = 0.0
    length_b: float = 0.0
    parts: list[tuple[Stretch, Stretch]] = field(default_factory=list)


def _corners(piece: Piece, corner_angle: float) -> list[int]:
    if len(piece.corners) >= 2:
        return sorted(set(int(c) for c in piece.corners))
    from efabric.patterns.regularise import side_breaks

    return [int(i) for i in side_breaks(piece.outline, corner_angle)]


def interior_angles(loop: np.ndarray) -> np.ndarray:
    """Interior angle at each vertex of a counter-clockwise polygon, degrees (180 = straight)."""
    return 180.0 - signed_turning_angles(loop)


def piece_stretches(piece: Piece, notch_vertices: tuple[int, ...] = (), corner_angle: float = 30.0
                    ) -> list[Stretch]:
    """The stretches of a piece's outline between consecutive corners."""
    p = piece.outline
    n = len(p)
    corners = _corners(piece, corner_angle)
    g = np.asarray(piece.grain, dtype=float)
    g = g / (np.linalg.norm(g) or 1.0)
    h = np.array([g[1], -g[0]])
    heights = p @ g
    lo, hi = float(heights.min()), float(heights.max())
    out = []
    for k, a in enumerate(corners):
        b = corners[(k + 1) % len(corners)]
        idx = BoundaryRange(piece.name, a, b, 1).indices(n)
        if len(corners) == 1:
            idx = [*range(a, n), *range(0, a + 1)]
        pts = p[idx]
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        length = float(seg.sum())
        if length <= 0:
            continue
        chord = pts[-1] - pts[0]
        c = float(np.linalg.norm(chord))
        unit = chord / c if c > 1e-12 else np.zeros(2)
        mid = float(np.mean(pts @ g))
        arc = np.concatenate([[0.0], np.cumsum(seg)]) / length
        pos = {v: arc[i] for i, v in enumerate(idx)}
        fractions = tuple(sorted(float(pos[v]) for v in notch_vertices if v in pos and 0 < pos[v] < 1))
        out.append(Stretch(piece.name, a, b, length, float(unit @ g), float(unit @ h),
                           (mid - lo) / (hi - lo) if hi > lo else 0.5, fractions,
                           (float(heights[a] - lo), float(heights[b] - lo))))
    return out


def _is_band(piece: Piece) -> bool:
    lo, hi = piece.outline.min(axis=0), piece.outline.max(axis=0)
    w, h = sorted(hi - lo)
    return piece_role(piece.name) == "band" or (w > 0 and h / w >= BAND_ASPECT)


def _may_close(piece: Piece, sa: Stretch, sb: Stretch) -> bool:
    """Whether two stretches of one piece may be sewn to each other: a sleeve's or leg's sides (the
    underarm, the inseam) or a band's two short ends; a body piece's halves mirror each other, and
    a band's long edges are folded, not sewn."""
    role = piece_role(piece.name)
    if role in ("sleeve", "leg"):
        return True
    if role == "band" or _is_band(piece):
        short = float(min(np.ptp(piece.outline, axis=0)))
        return max(sa.length, sb.length) <= 1.5 * short
    return False


def _reversed(s: Stretch) -> tuple[float, float]:
    """(along, across) of a stretch walked end -> start."""
    return -s.along, -s.across


def _refusal(sa: Stretch, sb: Stretch, sleeve: bool) -> str:
    """Why stretches a (walked forwards) and b (backwards) cannot be one seam, or ''."""
    ga = sa.along
    gb = _reversed(sb)[0]
    if abs(ga) > 0.2 and abs(gb) > 0.2 and ga * gb < 0:
        return "walk the grain in opposite senses"
    if sleeve:
        return ""
    if sa.piece != sb.piece and max(abs(ga), abs(gb)) >= 0.5:
        # along the grain, pieces stand side by side from their lowest points (a side seam):
        # a's start meets b's end and a's end b's start at about the same height
        allowed = max(RISE_TOLERANCE, 0.25 * max(sa.length, sb.length))
        if abs(sa.rise[0] - sb.rise[1]) > allowed or abs(sa.rise[1] - sb.rise[0]) > allowed:
            return "ends at different heights"
    if abs(abs(ga) - abs(gb)) > 0.6:
        return "one runs along the grain, the other across it"
    if abs(ga) < 0.5 and abs(gb) < 0.5 and sa.height < 0.5 and sb.height < 0.5:
        return "both run across the bottom of their pieces (hems)"
    return ""


def _length_gap(la: float, lb: float, tolerance: float, abs_tolerance: float) -> tuple[float, float]:
    """(|la - lb|, the allowed difference)."""
    return abs(la - lb), max(tolerance * max(la, lb), abs_tolerance)


def _notch_score(sa: Stretch, sb: Stretch) -> tuple[float, str]:
    na, nb = sa.notches, sb.notches  # both in the seam's walking order
    if not na and not nb:
        return 0.0, ""
    if len(na) == len(nb) and all(abs(x - y) < 0.05 for x, y in zip(na, nb, strict=True)):
        return 0.3, f"notches agree ({len(na)})"
    return -0.2, f"notches differ ({len(na)} / {len(nb)})"


def _kind(sa: Stretch, sb: Stretch, roles: tuple[str, str]) -> str:
    """A name for the kind of seam: side, shoulder, waist, sleeve, ... or ''."""
    if "sleeve" in roles and roles[0] != roles[1]:
        return "sleeve to armhole" if abs(sa.along) > 0.5 or abs(sb.along) > 0.5 else "sleeve"
    if roles[0] == "sleeve" and roles[1] == "sleeve":
        return "sleeve underarm"
    if {"front", "back"} == set(roles):
        if abs(sa.along) >= 0.5:
            return "side"
        return "shoulder" if sa.height > 0.5 and sb.height > 0.5 else ""
    if "band" in roles:
        return "band"
    return ""


def _range_notches(pattern: Pattern, r: BoundaryRange, notch_vertices: dict[str, tuple[int, ...]]
                   ) -> tuple[float, ...]:
    """Arc-length fractions (in walking order) of the notch vertices strictly inside a range."""
    marks = set(notch_vertices.get(r.piece, ()))
    if not marks:
        return ()
    outline = pattern.piece(r.piece).outline
    idx = r.indices(len(outline))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(outline[idx], axis=0), axis=1))])
    if arc[-1] <= 0:
        return ()
    return tuple(float(arc[k] / arc[-1]) for k, v in enumerate(idx) if v in marks and 0 < k < len(idx) - 1)


def _score(pattern: Pattern, sa: Stretch, sb: Stretch, gap: float, allowed: float) -> tuple[float, list[str]]:
    pa, pb = pattern.piece(sa.piece), pattern.piece(sb.piece)
    roles = (piece_role(pa.name), piece_role(pb.name))
    shorter = min(sa.length, sb.length)
    score = 1.0 - gap / allowed + 0.6 * shorter / (shorter + 0.1)
    reasons = [f"lengths {sa.length:.4f} / {sb.length:.4f} m agree to {gap * 1e3:.1f} mm"]
    kind = _kind(sa, sb, roles)
    if kind:
        score += 0.4
        reasons.append(f"{kind} seam by the piece names")
    if sa.piece == sb.piece:
        reasons.append("the two ends of a band" if _is_band(pa) else "a tube closed on itself")
    bonus, why = _notch_score(sa, sb)
    score += bonus
    if why:
        reasons.append(why)
    return score, reasons


def _candidates(pattern: Pattern, stretches: list[Stretch], tolerance: float, abs_tolerance: float
                ) -> dict[tuple[int, int], tuple[float, float]]:
    """(i, j) -> (gap, allowed) for stretch i walked forwards against stretch j backwards."""
    out = {}
    for i, sa in enumerate(stretches):
        for j, sb in enumerate(stretches):
            if j <= i:
                continue  # (i, j) and (j, i) are the same seam walked the other way
            gap, allowed = _length_gap(sa.length, sb.length, tolerance, abs_tolerance)
            if gap > allowed:
                continue
            roles = (piece_role(sa.piece), piece_role(sb.piece))
            if sa.piece == sb.piece and not _may_close(pattern.piece(sa.piece), sa, sb):
                continue
            if _refusal(sa, sb, "sleeve" in roles):
                continue
            out[(i, j)] = (gap, allowed)
    return out


def suggest_seams(
    pattern: Pattern,
    existing: list[Seam] | tuple[Seam, ...] = (),
    notch_vertices: dict[str, tuple[int, ...]] | None = None,
    *,
    tolerance: float = TOLERANCE,
    abs_tolerance: float = ABS_TOLERANCE,
    min_length: float = MIN_LENGTH,
    corner_angle: float = 30.0,
) -> list[Suggestion]:
    """Seams proposed for a pattern, best first, none on an outline edge that `existing` seams or
    another suggestion use, none of a stretch with itself. `notch_vertices[piece]`: outline vertices
    at notches."""
    notch_vertices = notch_vertices or {}
    stretches: list[Stretch] = []
    for piece in pattern.pieces:
        stretches += piece_stretches(piece, tuple(notch_vertices.get(piece.name, ())), corner_angle)
    found = _candidates(pattern, stretches, tolerance, abs_tolerance)
    # a candidate may be walked either way round: as (i fwd, j back) or (j fwd, i back)
    walked = {}
    for (i, j), gl in found.items():
        walked[(i, j)] = gl
        walked[(j, i)] = gl

    # chains: a candidate continued on both pieces through corners where the seam may lie flat
    angles = {piece.name: interior_angles(piece.outline) for piece in pattern.pieces}
    starting: dict[tuple, list[tuple[int, int]]] = {}  # (a piece, a start, b piece, b end) -> pairs
    for pair in walked:
        sa, sb = stretches[pair[0]], stretches[pair[1]]
        starting.setdefault((sa.piece, sa.start, sb.piece, sb.end), []).append(pair)

    def nexts(pair):
        sa, sb = stretches[pair[0]], stretches[pair[1]]
        if angles[sa.piece][sa.end] + angles[sb.piece][sb.start] < FLAT_ANGLE:
            return []
        return starting.get((sa.piece, sa.end, sb.piece, sb.start), [])

    followed = {q for pair in walked for q in nexts(pair)}
    chains: dict[tuple, list[tuple[int, int]]] = {}
    for pair in walked:
        if pair in followed:
            continue  # not the start of a chain
        chain = [pair]
        while True:
            step = [q for q in nexts(chain[-1]) if q not in chain]
            if not step:
                break
            chain.append(min(step, key=lambda q: walked[q][0]))
        key = tuple(sorted(tuple(sorted(p)) for p in chain))
        if key not in chains or len(chain) > len(chains[key]):
            chains[key] = chain
    for pair in walked:  # every single candidate too (parts of a chain where the chain conflicts)
        if pair[0] < pair[1]:
            chains.setdefault((pair,), [pair])

    proposals: list[Suggestion] = []
    for chain in chains.values():
        parts = [(stretches[i], stretches[j]) for i, j in chain]
        la = sum(a.length for a, _ in parts)
        lb = sum(b.length for _, b in parts)
        if min(la, lb) < min_length:
            continue
        gap, allowed = _length_gap(la, lb, tolerance, abs_tolerance)
        if gap > allowed:
            continue
        whole_a = Stretch(parts[0][0].piece, parts[0][0].start, parts[-1][0].end, la,
                          float(np.mean([a.along for a, _ in parts])), 0.0,
                          float(np.mean([a.height for a, _ in parts])), ())
        whole_b = Stretch(parts[0][1].piece, parts[-1][1].start, parts[0][1].end, lb,
                          float(np.mean([b.along for _, b in parts])), 0.0,
                          float(np.mean([b.height for _, b in parts])), ())
        seam = Seam(whole_a.range(1), whole_b.range(-1))
        whole_a = replace(whole_a, notches=_range_notches(pattern, seam.a, notch_vertices))
        whole_b = replace(whole_b, notches=_range_notches(pattern, seam.b, notch_vertices))
        score, reasons = _score(pattern, whole_a, whole_b, gap, allowed)
        if len(parts) > 1:
            reasons.append(f"{len(parts)} stretches in a row, flat through the corners between them")
        proposals.append(Suggestion(seam, score, reasons, la, lb, parts))
    proposals.sort(key=lambda s: (-s.score, -len(s.parts), s.seam.a.piece, s.seam.a.start))
    return _select(pattern, proposals, list(existing))


def _corner_conflict(pattern: Pattern, s: Suggestion, taken: list[Suggestion]) -> bool:
    """s would continue a taken seam between the same pieces through a corner where the two pieces'
    angles do not lie flat (an armhole after a side seam)."""
    angles = {}

    def angle(piece, v):
        if piece not in angles:
            angles[piece] = interior_angles(pattern.piece(piece).outline)
        return angles[piece][v]

    def swapped(parts):
        return [(b, a) for a, b in reversed(parts)]

    for t in taken:
        for tp in (t.parts, swapped(t.parts)):
            for x, y in ((s.parts, tp), (tp, s.parts)):
                (a1, b1), (a2, b2) = x[-1], y[0]
                if (a1.piece == a2.piece and b1.piece == b2.piece and a1.end == a2.start
                        and b2.end == b1.start
                        and angle(a1.piece, a1.end) + angle(b1.piece, b1.start) < FLAT_ANGLE):
                    return True
    return False


def _select(pattern: Pattern, proposals: list[Suggestion], existing: list[Seam]) -> list[Suggestion]:
    used: dict[str, set[int]] = {}

    def edges(r: BoundaryRange) -> set[int]:
        return set(range_edges(r, len(pattern.piece(r.piece).outline)))

    for seam in existing:
        for r in (seam.a, seam.b):
            if r.piece in pattern.names():
                used.setdefault(r.piece, set()).update(edges(r))
    taken: list[Suggestion] = []
    for s in proposals:
        ea, eb = edges(s.seam.a), edges(s.seam.b)
        if s.seam.a.piece == s.seam.b.piece and ea & eb:
            continue
        if ea & used.get(s.seam.a.piece, set()) or eb & used.get(s.seam.b.piece, set()):
            continue
        if _corner_conflict(pattern, s, taken):
            continue
        taken.append(s)
        used.setdefault(s.seam.a.piece, set()).update(ea)
        used.setdefault(s.seam.b.piece, set()).update(eb)
    names: set[str] = {seam.name for seam in existing}
    for s in taken:
        s.seam = Seam(s.seam.a, s.seam.b, _name(s, names))
    return taken


def _name(s: Suggestion, taken: set[str]) -> str:
    kind = next((r.split(" seam by")[0] for r in s.reasons if r.endswith("by the piece names")), "seam")
    base = re.sub(r"[^A-Za-z0-9]+", "_", kind).strip("_") or "seam"
    k = 1
    while f"{base}{k}" in taken:
        k += 1
    taken.add(f"{base}{k}")
    return f"{base}{k}"


NOTCH_SNAP = 0.002  # m: a source notch this close to an outline vertex is at that vertex


def project_notches(project, directory=None) -> dict[str, tuple[np.ndarray, tuple[int, ...]]]:
    """Notches of a project's pieces, read from its source file (the project keeps none): per piece,
    the notch points (k, 2) m on its outline and the outline vertices at them. Pieces unfolded in
    the project get their notches mirrored across the recorded fold; renamed pieces follow their
    names; pieces mirrored or copied, and projects whose source is not there, have none."""
    import warnings
    from pathlib import Path

    from efabric.errors import EfabricError
    from efabric.patterns.pipeline import read_pattern_file

    config = project.config
    if not config.source:
        return {}
    where = [Path(config.source)] + ([Path(directory) / config.source] if directory is not None else [])
    source = next((p for p in where if p.is_file()), None)
    if source is None:
        return {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pattern, _ = read_pattern_file(source, config.units or None, config.size or None)
    except EfabricError:
        return {}
    points = {p.name: np.asarray(p.notches, dtype=float).reshape(-1, 2) for p in pattern.pieces}
    for op in config.operations:
        if op.op == "rename" and op.piece in points:
            points[op.new] = points.pop(op.piece)
        elif op.op in ("mirror", "copy", "delete"):
            points.pop(op.new or op.piece, None)
        elif op.op == "unfold" and op.piece in points and op.fold is not None:
            from efabric.patterns.operations import _reflect

            f = np.asarray(op.fold, dtype=float)
            d = (f[1] - f[0]) / (np.linalg.norm(f[1] - f[0]) or 1.0)
            points[op.piece] = np.vstack([points[op.piece], _reflect(points[op.piece], f[0], d)])
    out = {}
    for piece in project.pattern.pieces:
        q = points.get(piece.name)
        if q is None or not len(q):
            continue
        dist = np.linalg.norm(q[:, None, :] - piece.outline[None, :, :], axis=2)
        near = dist.argmin(axis=1)
        keep = dist[np.arange(len(q)), near] <= NOTCH_SNAP
        vertices = tuple(sorted(set(int(v) for v in near[keep])))
        if vertices:
            out[piece.name] = (piece.outline[list(vertices)], vertices)
    return out
