"""Unfolding half pieces: a piece cut on the fold is drawn as one half whose outline runs along the
fold (mirror) line; unfolding mirrors the half across that line and joins both into one outline.

The fold is the whole straight stretch of the outline that the fold line lies on (within
`FOLD_TOLERANCE` of the piece's size). Its two end points stay outline vertices and corners; the
points between them disappear with the fold. The axis is the line through those two end points, so
the result is exactly symmetric. The original half keeps its vertices in order and, where vertex 0
survives, its numbering from vertex 0 on; the mirror image follows it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.operations import _reflect, _with_pieces
from efabric.patterns.pieces import Pattern, Piece, polygon_area
from efabric.patterns.seams import BoundaryRange, Seam
from efabric.patterns.validate import segment_crossings

# Points within this fraction of the piece's bounding-box diagonal of the fold line are on it.
FOLD_TOLERANCE = 1e-4
FOLD_EDGE = "fold edge"  # the `line` of a fold given by its outline end points (a seam file's `fold`)


class NotOnOutline(PatternError):
    """The fold line lies on no edge of the piece's outline (a piece drawn whole, say)."""


def _size(piece: Piece) -> float:
    return float(np.hypot(*np.ptp(piece.outline, axis=0)))


def line_label(line: str) -> str:
    """How messages name a fold line: `the mirror line` or `internal line 'NAME'`."""
    if line == FOLD_EDGE:
        return "the fold"
    return "the mirror line" if line == "mirror" else f"internal line {line!r}"


def line_names(piece: Piece) -> list[str]:
    """The name of each internal line ("" where it has none)."""
    names = list(piece.internal_line_names)[: len(piece.internal_lines)]
    return names + [""] * (len(piece.internal_lines) - len(names))


def has_fold_line(piece: Piece, line: str = "mirror") -> bool:
    """Whether the piece has its mirror line (`line` = "mirror") or an internal line named `line`."""
    if line == "mirror":
        return piece.mirror_line is not None
    return any(n.casefold() == line.casefold() for n in line_names(piece))


def fold_lines(piece: Piece, line: str = "mirror") -> list[np.ndarray]:
    """The candidate fold lines of a piece as (k, 2) point arrays: its mirror line (`line` =
    "mirror"), or its internal lines named `line` (case-insensitive); PatternError if it has none."""
    if line == "mirror":
        if piece.mirror_line is None:
            raise PatternError("piece has no mirror line to unfold about", item=piece.name)
        return [np.asarray(piece.mirror_line, dtype=float)]
    names = line_names(piece)
    found = [np.asarray(il, dtype=float) for il, n in zip(piece.internal_lines, names, strict=True)
             if n.casefold() == line.casefold()]
    if not found:
        known = sorted({n for n in names if n})
        listed = f" (named lines: {', '.join(known)})" if known else " (its internal lines have no names)"
        raise PatternError(f"piece has no internal line named {line!r}{listed}", item=piece.name)
    return found


@dataclass(frozen=True)
class Fold:
    """Where a piece folds: outline vertices `first`, first+1, ..., `last` (counter-clockwise,
    wrapping) lie on the fold line; `first` and `last` are its end points."""

    first: int
    last: int

    def run(self, n: int) -> list[int]:
        """The fold's outline vertices from `first` to `last`."""
        return [(self.first + k) % n for k in range((self.last - self.first) % n + 1)]


def find_fold(piece: Piece, points: np.ndarray, line: str = "mirror") -> Fold:
    """The straight stretch of the outline that the line through `points` lies on.

    PatternError naming the piece when the line is not straight, lies on no outline edge, meets the
    outline in several separate stretches, or the outline runs clockwise.
    """
    what = line_label(line)
    p = piece.outline
    n = len(p)
    tol = FOLD_TOLERANCE * _size(piece)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    a, b = pts[0], pts[-1]
    length = float(np.hypot(*(b - a)))
    if len(pts) < 2 or length <= tol:
        raise PatternError(f"{what} has zero length", item=piece.name)
    d = (b - a) / length
    normal = np.array([-d[1], d[0]])
    if np.abs((pts - a) @ normal).max() > tol:
        raise PatternError(f"{what} is not straight", item=piece.name)
    if polygon_area(p) <= 0:
        raise PatternError("outline runs clockwise; cannot unfold", item=piece.name)
    on = np.abs((p - a) @ normal) <= tol
    if on.all():
        raise PatternError(f"every outline vertex is on {what}", item=piece.name)
    s = (p - a) @ d
    # maximal runs of consecutive on-line vertices (at least one edge) that overlap the drawn line
    start = int(np.flatnonzero(~on)[0])
    runs, current = [], []
    for k in range(1, n + 1):
        i = (start + k) % n
        if on[i]:
            current.append(i)
        elif current:
            runs.append(current)
            current = []
    runs = [r for r in runs if len(r) >= 2 and min(s[r].max(), length) - max(s[r].min(), 0.0) > tol]
    if not runs:
        gap = max(_distance_to_outline(a + t * (b - a), p) for t in np.linspace(0.0, 1.0, 9))
        raise NotOnOutline(
            f"{what} is not on the outline's boundary (up to {gap * 1e3:.3g} mm from it, tolerance"
            f" {tol * 1e3:.3g} mm{'; unfolded already?' if line == 'mirror' else ''})",
            item=piece.name,
        )
    if len(runs) > 1:
        raise PatternError(
            f"{what} meets the outline in {len(runs)} separate stretches: unfolding would make the"
            " outline touch itself",
            item=piece.name,
        )
    return Fold(runs[0][0], runs[0][-1])


def _distance_to_outline(q: np.ndarray, loop: np.ndarray) -> float:
    ab = np.roll(loop, -1, axis=0) - loop
    t = np.einsum("ij,ij->i", q - loop, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(t, 0.0, 1.0)
    return float(np.hypot(*(loop + t[:, None] * ab - q).T).min())


@dataclass(frozen=True)
class Unfolded:
    """An unfolded piece and how its outline relates to the half's.

    `old_to_new[i]`: new index of the half's vertex i (the fold's inner vertices are absent);
    `mirror[j]`: index of the mirror image of new vertex j (the fold's ends are their own);
    `fold`: new indices of the fold's two end points; `removed`: the half's vertices that went
    with the fold; `axis`: a point on and the unit direction of the mirror axis.
    """

    piece: Piece
    old_to_new: dict[int, int]
    mirror: np.ndarray
    fold: tuple[int, int]
    removed: tuple[int, ...]
    axis: tuple[np.ndarray, np.ndarray]
    line: str = "mirror"

    @property
    def points(self) -> np.ndarray:
        """The fold's two end points, (2, 2) m."""
        return self.piece.outline[list(self.fold)]


def _off_line(points: np.ndarray, origin: np.ndarray, d: np.ndarray, tol: float) -> np.ndarray:
    """Which of `points` lie farther than `tol` from the axis."""
    rel = np.asarray(points, dtype=float).reshape(-1, 2) - origin
    return np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) > tol


def _mirror_points(points: np.ndarray, origin: np.ndarray, d: np.ndarray, tol: float) -> np.ndarray:
    """`points` and the mirror images of those off the axis (points on it are kept once)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    off = _off_line(p, origin, d, tol)
    return np.vstack([p, _reflect(p[off], origin, d)]) if off.any() else p


def unfold_piece(
    piece: Piece, line: str = "mirror", points: np.ndarray | list[np.ndarray] | None = None
) -> Unfolded:
    """Unfold a half piece about its mirror line (`line` = "mirror"), its internal line named
    `line`, or the line through `points` when given (a (k, 2) array, or a list of candidates of
    which the first on the outline is taken; `line` then only names it in messages).

    Outline: the half, then its mirror image, one counter-clockwise polygon without the fold's
    inner points. Grain and grain line are kept (one piece of cloth has one grain); notches, drill
    holes, internal lines and holes are mirrored too, those on the fold line kept once; corners and
    belt points are remapped and mirrored, the fold's end points become corners. The mirror line is
    kept (it is now the centre line).
    """
    if points is not None:
        candidates = [np.asarray(q, dtype=float) for q in (points if isinstance(points, list) else [points])]
    else:
        candidates = fold_lines(piece, line)
    fold, error = None, None
    for candidate in candidates:  # several internal lines of that name: the one on the outline
        try:
            fold = find_fold(piece, candidate, line)
            break
        except NotOnOutline as ex:
            error = error or ex
    if fold is None:
        raise error
    p = piece.outline
    n = len(p)
    tol = FOLD_TOLERANCE * _size(piece)
    run = fold.run(n)
    origin = p[fold.first]
    d = p[fold.last] - origin
    d = d / np.linalg.norm(d)
    # the half from the fold's last point round to its first: h_0 .. h_m
    half = [(fold.last + k) % n for k in range(n - len(run) + 2)]
    m = len(half) - 1
    rel = p[half[1:-1]] - origin
    side = d[0] * rel[:, 1] - d[1] * rel[:, 0]  # the half lies left of first -> last
    bad = np.flatnonzero(side <= tol)
    if bad.size:
        k = half[1 + int(bad[0])]
        where = "across" if side[bad[0]] < -tol else "on"
        raise PatternError(
            f"unfolding would make the outline intersect itself: vertex {k} ({p[k, 0]:.6g},"
            f" {p[k, 1]:.6g} m) lies {where} {line_label(line)}",
            item=piece.name,
        )
    mirrored = _reflect(p[half[1:-1]], origin, d)[::-1]  # R(h_{m-1}) .. R(h_1)
    outline = np.vstack([p[half], mirrored])
    N = 2 * m
    k0 = half.index(0) if 0 in half else 0  # keep vertex 0 first where it survives
    outline = np.roll(outline, -k0, axis=0)
    old_to_new = {old: (k - k0) % N for k, old in enumerate(half)}
    mirror = np.array([(-j - 2 * k0) % N for j in range(N)])
    crossings = segment_crossings(outline)
    if crossings:
        i, j = crossings[0]
        raise PatternError(
            f"unfolding would make the outline intersect itself: edge {i} meets edge {j}", item=piece.name
        )

    def indices(old: tuple[int, ...]) -> tuple[int, ...]:
        kept = [old_to_new[i] for i in old if i in old_to_new]
        return tuple(sorted(set(kept) | {int(mirror[j]) for j in kept}))

    fold_ends = (old_to_new[fold.last], old_to_new[fold.first])
    holes = []
    for h in piece.holes:
        if not _off_line(h, origin, d, tol).all():
            raise PatternError("a hole touches the fold line; cannot unfold", item=piece.name)
        holes += [h, _reflect(h, origin, d)[::-1]]
    lines, names = [], []
    for il, name in zip(piece.internal_lines, line_names(piece), strict=True):
        lines.append(il)
        names.append(name)
        if _off_line(il, origin, d, tol).any():
            lines.append(_reflect(il, origin, d))
            names.append(name)
    new = piece.with_(
        outline=outline,
        holes=tuple(holes),
        notches=_mirror_points(piece.notches, origin, d, tol),
        drill_holes=_mirror_points(piece.drill_holes, origin, d, tol),
        internal_lines=tuple(lines),
        internal_line_names=tuple(names) if any(names) else (),
        corners=tuple(sorted(set(indices(piece.corners)) | set(fold_ends))),
        belt_points=indices(piece.belt_points),
    )
    removed = tuple(i for i in run[1:-1])
    return Unfolded(new, old_to_new, mirror, fold_ends, removed, (origin, d), line)


def remap_unfolded_range(r: BoundaryRange, n_half: int, unfolded: Unfolded) -> BoundaryRange:
    """A range on the half, renumbered to the same points of the unfolded outline.

    A range that walks along the fold (an edge between two fold vertices) or ends inside it has no
    such points: PatternError.
    """
    interior = set(unfolded.removed)
    idx = r.indices(n_half)
    fold_vertices = interior | {i for i, j in unfolded.old_to_new.items() if j in unfolded.fold}
    if not all(0 <= i < n_half for i in (r.start, r.end)):
        raise PatternError(f"range {r.piece}:{r.start}-{r.end} is outside 0..{n_half - 1}")
    along = any(i in fold_vertices and j in fold_vertices for i, j in zip(idx[:-1], idx[1:], strict=True))
    if along or any(i in interior for i in idx):
        raise PatternError(
            f"its range {r.piece}:{r.start}-{r.end}{':rev' if r.direction < 0 else ''} runs along the"
            f" fold; unfolding {r.piece} would leave it without those points (change or delete the seam)",
        )
    return replace(r, start=unfolded.old_to_new[r.start], end=unfolded.old_to_new[r.end])


def mirror_range(r: BoundaryRange, unfolded: Unfolded) -> BoundaryRange:
    """The mirror image of a range of an unfolded piece (walking the other way)."""
    m = unfolded.mirror
    return replace(r, start=int(m[r.start]), end=int(m[r.end]), direction=-r.direction)


def _twin_name(name: str, taken: set[str]) -> str:
    if not name:
        return ""
    candidate, k = f"{name}-mirrored", 2
    while candidate in taken:
        candidate, k = f"{name}-mirrored{k}", k + 1
    taken.add(candidate)
    return candidate


def _same_way(a: BoundaryRange, b: BoundaryRange, pattern: Pattern, unfolded: dict[str, Unfolded]) -> bool:
    """Whether a seam with a range on an unfolded half walks both ranges the same way round their
    counter-clockwise outlines. Two pieces sewn into one consistently oriented surface (both right
    sides out) run the shared edge in opposite directions, so such a seam, written on the halves
    as drawn, means the mirror image of one of them (a front half sewn to a back half drawn with
    its fold on the same side)."""
    if a.piece not in unfolded and b.piece not in unfolded:
        return False

    def length(r: BoundaryRange) -> int:
        piece = unfolded[r.piece].piece if r.piece in unfolded else pattern.piece(r.piece)
        return len(r.indices(len(piece.outline)))

    return a.direction == b.direction and min(length(a), length(b)) >= 2


@dataclass
class UnfoldReport:
    """What `unfold_pieces` did: per unfolded piece its `Unfolded`, the seams added as mirror
    images, and the pieces passed over (name, reason)."""

    unfolded: dict[str, Unfolded]
    twins: list[str]
    skipped: list[tuple[str, str]]


def unfold_pieces(
    pattern: Pattern,
    seams: list[Seam],
    names: list[str] | None = None,
    line: str = "mirror",
    points: dict[str, np.ndarray | list[np.ndarray]] | None = None,
) -> tuple[Pattern, list[Seam], UnfoldReport]:
    """Unfold the pieces `names` (all at once) about their mirror line or internal line `line`
    (`points[name]`: the fold line's end points instead, as recorded in a project).

    `names` None unfolds every piece that has such a line on its outline and skips the others
    (a warning for a line that is not on the outline, say of a piece drawn whole); named pieces
    that cannot be unfolded raise PatternError naming the piece.

    Seams follow: a range on a half keeps pointing at the same points; a seam whose ranges all lie
    on pieces unfolded here gets a mirror-image twin (`NAME-mirrored`) sewing the mirrored halves;
    a seam with a range that runs along a fold is refused (PatternError naming the seam). A seam
    whose two ranges walk their outlines the same way (`_same_way`) sews a half's range to the
    mirror image of the other range (and its twin the other way round).
    """
    points = points or {}
    automatic = names is None
    if automatic:
        names = [p.name for p in pattern.pieces]
    else:
        for name in names:
            pattern.piece(name)
        if len(set(names)) < len(names):
            raise PatternError("a piece is named twice", item=next(n for n in names if names.count(n) > 1))
    unfolded: dict[str, Unfolded] = {}
    skipped: list[tuple[str, str]] = []
    for name in names:
        piece = pattern.piece(name)
        try:
            unfolded[name] = unfold_piece(piece, line, points.get(name))
        except NotOnOutline as ex:
            if not automatic:
                raise
            skipped.append((name, ex.problem))
            warnings.warn(f"{name}: {ex.problem}; left as it is", stacklevel=2)
        except PatternError as ex:
            if automatic and not has_fold_line(piece, line):
                skipped.append((name, ex.problem))
                continue
            raise
    sizes = {name: len(pattern.piece(name).outline) for name in unfolded}

    def fix(r: BoundaryRange, seam: Seam, k: int) -> BoundaryRange:
        if r.piece not in unfolded:
            return r
        try:
            return remap_unfolded_range(r, sizes[r.piece], unfolded[r.piece])
        except PatternError as ex:
            raise PatternError(ex.problem, item=f"seam {seam.name or f'#{k}'}") from None

    new_seams, twins = [], []
    taken = {s.name for s in seams}
    for k, seam in enumerate(seams):
        a, b = fix(seam.a, seam, k), fix(seam.b, seam, k)
        if _same_way(a, b, pattern, unfolded):
            if b.piece in unfolded:
                b = mirror_range(b, unfolded[b.piece])
            else:
                a = mirror_range(a, unfolded[a.piece])
        new_seams.append(replace(seam, a=a, b=b))
        if seam.a.piece in unfolded and seam.b.piece in unfolded:
            ta, tb = mirror_range(a, unfolded[a.piece]), mirror_range(b, unfolded[b.piece])
            size = {k: len(u.piece.outline) for k, u in unfolded.items()}
            if all(t.indices(size[t.piece]) == r.indices(size[r.piece]) for t, r in ((ta, a), (tb, b))):
                continue  # a seam of fold end points only is its own mirror image
            twin = Seam(ta, tb, _twin_name(seam.name, taken))
            twins.append(twin)
    pieces = [unfolded[p.name].piece if p.name in unfolded else p for p in pattern.pieces]
    report = UnfoldReport(unfolded, [t.name for t in twins], skipped)
    return _with_pieces(pattern, pieces), new_seams + twins, report


def mirror_twins(raw: list[Seam], placed: list[Seam], mirrors: dict[str, str], sizes: dict[str, int],
                 report: UnfoldReport | None) -> list[Seam]:
    """Twins on mirrored copies (`mirrors`: copy -> source, outline i of a source of n vertices
    being (n - i) mod n of its copy): a seam whose ranges lie on sources, or on a source and a
    piece unfolded here, sews the copies and the unfolded pieces' other halves. `raw` are the seams
    as read, `placed` the same seams after unfolding (`sizes`: outline lengths as read)."""
    copy_of = {source: new for new, source in mirrors.items()}
    unfolded = report.unfolded if report is not None else {}
    taken = {s.name for s in placed}
    twins = []
    for seam, moved in zip(raw, placed, strict=True):
        ends = ((seam.a, moved.a), (seam.b, moved.b))
        if not any(r.piece in copy_of for r, _ in ends) or not all(
                r.piece in copy_of or r.piece in unfolded for r, _ in ends):
            continue
        a, b = (replace(r, piece=copy_of[r.piece], start=(-r.start) % sizes[r.piece],
                        end=(-r.end) % sizes[r.piece], direction=-r.direction) if r.piece in copy_of
                else mirror_range(m, unfolded[r.piece]) for r, m in ends)
        twins.append(Seam(a, b, _twin_name(seam.name, taken)))
    return twins


def _source_lines(project, directory, names: list[str], line: str) -> dict[str, list[np.ndarray]]:
    """Internal lines named `line` of the pieces `names`, from the project's source file (the
    project does not keep internal lines)."""
    from pathlib import Path

    from efabric.patterns.pipeline import read_pattern_file

    config = project.config
    where = [Path(config.source)]
    if directory is not None:
        where.append(Path(directory) / config.source)
    source = next((p for p in where if config.source and p.is_file()), None)
    if source is None:
        raise PatternError(
            f"the project keeps no internal lines and its source file {config.source!r} is not there;"
            f" unfold at import instead (efabric pattern import --unfold {line})",
            item=names[0] if names else None,
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the import warned already
        pattern, _ = read_pattern_file(source, config.units or None, config.size or None)
    out = {}
    for name in names:
        if name not in pattern.names():
            raise PatternError(f"no piece of this name in the source {source} to take {line!r} from",
                               item=name)
        out[name] = fold_lines(pattern.piece(name), line)
    return out


def unfold_project_pieces(project, names: list[str], line: str = "mirror", directory=None) -> UnfoldReport:
    """Unfold pieces of a `GarmentProject` in place (`unfold_pieces`): their meshes are dropped and
    each unfold is recorded in the project's operations with its fold's end points. An internal line
    named `line` is read from the project's source file (looked up as given, then inside
    `directory`)."""
    points = None if line == "mirror" else _source_lines(project, directory, names, line)
    project.pattern, project.seams, report = unfold_pieces(
        project.pattern, project.seams, names, line, points
    )
    record_unfolds(project, report)
    return report


def record_unfolds(project, report: UnfoldReport) -> None:
    """Drop the meshes of the unfolded pieces and append their `unfold` operations."""
    from efabric.patterns.project import Operation

    ops = []
    for name, u in report.unfolded.items():
        project.meshes.pop(name, None)
        fold = [(float(x), float(y)) for x, y in u.points]
        together = [other for other in report.unfolded if other != name]
        ops.append(Operation(op="unfold", piece=name, line=u.line, fold=fold, together=together))
    project.config = project.config.model_copy(update={"operations": [*project.config.operations, *ops]})
