"""Contour regularisation (E-Fabric paper, sec. 2): split the outline into sides at sharp turns,
then redistribute points evenly by arc length along each side."""

from __future__ import annotations

import math

import numpy as np

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece, polygon_perimeter
from efabric.patterns.seams import Seam, check_seams, remap_seams, resample_seam

# Boundary points (outlines and holes of all pieces) a regularisation may make, at most: beyond it
# the meshes would take minutes and gigabytes. Raise it with `max_points=`.
MAX_BOUNDARY_POINTS = 200_000
# Points one graded side may get, at most.
MAX_SIDE_POINTS = 200_000


def _real(x) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool | np.bool_)


def check_settings(corner_angle: float, points_per_side: int | None, spacing: float | None,
                   grading: float | None, item: str | None = None) -> None:
    """PatternError for a setting that is not a finite number in its range."""
    if (points_per_side is None) == (spacing is None):
        raise PatternError("give exactly one of points per side or spacing", item=item)
    if not (_real(corner_angle) and 0.0 < corner_angle <= 180.0):
        raise PatternError(f"corner angle must be a number of degrees in (0, 180], got {corner_angle!r}",
                           item=item)
    if points_per_side is not None and (isinstance(points_per_side, bool)
                                        or not isinstance(points_per_side, int | np.integer)
                                        or points_per_side < 0):
        raise PatternError(f"points per side must be an integer >= 0, got {points_per_side!r}", item=item)
    if spacing is not None and not (_real(spacing) and 0.0 < spacing < math.inf):
        raise PatternError(f"spacing must be a finite number > 0 m, got {spacing!r}", item=item)
    if grading is not None and not (_real(grading) and 0.0 <= grading < math.inf):
        raise PatternError(f"grading must be a finite number >= 0, got {grading!r}", item=item)


def estimated_points(piece: Piece, corner_angle: float, points_per_side: int | None,
                     spacing: float | None) -> float:
    """About how many boundary points (outline and holes) regularising `piece` makes."""
    total = 0.0
    for k, loop in enumerate((piece.outline, *piece.holes)):
        if points_per_side is not None:
            keep = (*piece.corners, *piece.belt_points) if k == 0 else ()
            sides = len(side_breaks(loop, corner_angle, tuple(keep))) + (len(piece.notches) if k == 0 else 0)
            total += sides * (float(points_per_side) + 1.0)
        else:
            total += max(3.0, polygon_perimeter(loop) / spacing)
    return total


def check_point_budget(estimate: float, max_points: int, item: str | None = None) -> None:
    if estimate > max_points:
        raise PatternError(
            f"regularising would make about {estimate:.3g} boundary points, more than the limit of "
            f"{max_points} (use a larger --spacing or fewer --points-per-side; max_points= raises it)",
            item=item)


def signed_turning_angles(loop: np.ndarray) -> np.ndarray:
    """Turning angle at each vertex of a closed polygon, degrees (0 = straight on, positive = a
    left turn: convex on a counter-clockwise outline)."""
    p = np.asarray(loop, dtype=float)
    d_in = p - np.roll(p, 1, axis=0)
    d_out = np.roll(p, -1, axis=0) - p
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = np.einsum("ij,ij->i", d_in, d_out)
    return np.degrees(np.arctan2(cross, dot))


def turning_angles(loop: np.ndarray) -> np.ndarray:
    """Absolute turning angle at each vertex of a closed polygon, degrees (0 = straight on)."""
    return np.abs(signed_turning_angles(loop))


def side_breaks(loop: np.ndarray, corner_angle: float, keep: tuple[int, ...] = ()) -> np.ndarray:
    """Sorted vertex indices where one side ends and the next begins: turns >= corner_angle plus `keep`.

    A loop without any is one side from vertex 0 round to itself.
    """
    n = len(loop)
    sharp = np.flatnonzero(turning_angles(loop) >= corner_angle)
    breaks = np.unique(np.concatenate([sharp, np.asarray(keep, dtype=int) % n])).astype(int)
    return breaks if len(breaks) else np.array([0])


def _segment_counts(lengths: np.ndarray, points_per_side: int | None, spacing: float | None) -> np.ndarray:
    if points_per_side is not None:
        counts = np.full(len(lengths), points_per_side + 1, dtype=int)
    else:
        counts = np.maximum(1, np.rint(lengths / spacing)).astype(int)
    while counts.sum() < 3:  # a polygon needs three vertices
        counts[np.argmax(lengths / counts)] += 1
    return counts


def graded_positions(length: float, size: float, start: float, end: float, growth: float) -> np.ndarray:
    """Arc positions (from 0, the far end excluded) of points along a side of `length` m whose spacing
    grows from `start` and `end` at the two ends, by about `growth` per segment, up to `size`.

    The size field g(t) = min(size, start + (growth-1) t, end + (growth-1) (length-t)) is integrated
    as u(t) = int dt/g; points sit at equal steps of u.
    """
    t = np.linspace(0.0, length, 1025)
    g = np.minimum.reduce(
        [np.full_like(t, size), start + (growth - 1.0) * t, end + (growth - 1.0) * (length - t)]
    )
    inv = 1.0 / g
    u = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(t))])
    if not u[-1] <= MAX_SIDE_POINTS:
        raise PatternError(f"a graded side would get about {u[-1]:.3g} points, more than {MAX_SIDE_POINTS}"
                           " (grading close to 1 next to a very short side?)")
    count = max(1, int(np.rint(u[-1])))
    return np.interp(u[-1] * np.arange(count) / count, u, t)


def resample_loop(
    loop: np.ndarray,
    breaks: np.ndarray,
    points_per_side: int | None,
    spacing: float | None,
    grading: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Points spaced evenly by arc length along each side between consecutive `breaks`.

    With a spacing and `grading` r > 1, a side next to a side with much shorter segments (by more
    than r) grades its spacing from that length up, about r per segment, so that no triangle at
    the side end is forced to be thin. Returns the new loop and the new index of each break (break
    vertices are copied exactly).
    """
    p = np.asarray(loop, dtype=float)
    n = len(p)
    new_points: list[np.ndarray] = []
    new_index = np.zeros(len(breaks), dtype=int)
    ends = np.append(breaks[1:], breaks[0] + n)
    sides = [np.arange(b, e + 1) % n for b, e in zip(breaks, ends, strict=True)]
    lengths = np.array([np.linalg.norm(np.diff(p[s], axis=0), axis=1).sum() for s in sides])
    counts = _segment_counts(lengths, points_per_side, spacing)
    seg = lengths / counts
    m = len(sides)
    for k, (side, count) in enumerate(zip(sides, counts, strict=True)):
        pts = p[side]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        new_index[k] = sum(len(q) for q in new_points)
        if s[-1] == 0.0:
            new_points.append(pts[:1])
            continue
        target = s[-1] * np.arange(count) / count
        if spacing is not None and grading is not None and grading > 1.0:
            before, after = (seg[j] if seg[j] > 0 else seg[k] for j in ((k - 1) % m, (k + 1) % m))
            if min(before, after) * grading < seg[k]:
                target = graded_positions(s[-1], seg[k], min(before, seg[k]), min(after, seg[k]), grading)
        x = np.interp(target, s, pts[:, 0])
        y = np.interp(target, s, pts[:, 1])
        side_pts = np.column_stack([x, y])
        side_pts[0] = pts[0]
        new_points.append(side_pts)
    return np.concatenate(new_points), new_index


# A notch within this distance (m) of the outline marks a vertex there.
NOTCH_TOLERANCE = 1e-4


def with_notch_vertices(
    loop: np.ndarray, notches: np.ndarray, tol: float = NOTCH_TOLERANCE
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The loop with a vertex at every notch within `tol` of it (inserted where the notch lies on an
    edge), the map old vertex -> new vertex, and the notch vertices' new indices."""
    p = np.asarray(loop, dtype=float)
    n = len(p)
    a, ab = p, np.roll(p, -1, axis=0) - p
    at_vertex: list[int] = []
    inserts: list[tuple[int, float]] = []
    for q in np.asarray(notches, dtype=float).reshape(-1, 2):
        d = np.hypot(*(p - q).T)
        if d.min() <= tol:
            at_vertex.append(int(d.argmin()))
            continue
        t = np.clip(
            np.einsum("ij,ij->i", q - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1
        )
        dist = np.hypot(*(a + t[:, None] * ab - q).T)
        e = int(dist.argmin())
        if dist[e] <= tol:
            inserts.append((e, float(t[e])))
    if not inserts:
        return p, np.arange(n), sorted(set(at_vertex))
    inserts = sorted(set(inserts))
    extra = np.bincount([e for e, _ in inserts], minlength=n)
    old_to_new = np.concatenate([[0], np.cumsum(extra + 1)[:-1]]).astype(int)
    rows = []
    for e in range(n):
        rows.append(p[e])
        rows += [p[e] + t * ab[e] for edge, t in inserts if edge == e]
    inserted = [int(old_to_new[e]) + 1 + k for e in range(n) for k in range(extra[e])]
    return np.array(rows), old_to_new, sorted(set(old_to_new[at_vertex].tolist()) | set(inserted))


def regularise(
    piece: Piece,
    corner_angle: float = 30.0,
    points_per_side: int | None = None,
    spacing: float | None = None,
    grading: float | None = 1.5,
    max_points: int = MAX_BOUNDARY_POINTS,
) -> tuple[Piece, dict[int, int]]:
    """Regularised copy of `piece` and the map old outline index -> new index of every side end.

    Sides end at turns >= `corner_angle` degrees, at `piece.corners` and `piece.belt_points`, and at
    notches on the outline (a notch on an edge first becomes a vertex there).
    Each side gets `points_per_side` new points between its ends, or segments close to `spacing` m
    (graded by `grading` next to much shorter sides, see `resample_loop`; None: never graded).
    Holes are regularised the same way. The new piece's corners are all side ends.
    Settings that are not finite or in range, and more than `max_points` boundary points expected,
    are refused before any work (PatternError with the estimate).
    """
    check_settings(corner_angle, points_per_side, spacing, grading, item=piece.name)
    n = len(piece.outline)
    for i in (*piece.corners, *piece.belt_points):
        if not 0 <= i < n:
            raise PatternError(f"corner or belt point {i} is outside 0..{n - 1}", item=piece.name)
    check_point_budget(estimated_points(piece, corner_angle, points_per_side, spacing), max_points,
                       item=piece.name)
    loop, old_to_loop, notch_nodes = with_notch_vertices(piece.outline, piece.notches)
    keep = (*old_to_loop[list(piece.corners)], *old_to_loop[list(piece.belt_points)], *notch_nodes)
    breaks = side_breaks(loop, corner_angle, tuple(int(i) for i in keep))
    outline, new_index = resample_loop(loop, breaks, points_per_side, spacing, grading)
    loop_to_new = dict(zip(breaks.tolist(), new_index.tolist(), strict=True))
    mapping = {old: loop_to_new[int(j)] for old, j in enumerate(old_to_loop) if int(j) in loop_to_new}
    holes = tuple(
        resample_loop(h, side_breaks(h, corner_angle), points_per_side, spacing, grading)[0]
        for h in piece.holes
    )
    new = piece.with_(
        outline=outline,
        holes=holes,
        corners=tuple(int(j) for j in new_index),
        belt_points=tuple(mapping[i] for i in piece.belt_points),
    )
    return new, mapping


def regularise_pattern(
    pattern: Pattern,
    seams: list[Seam],
    corner_angle: float = 30.0,
    points_per_side: int | None = None,
    spacing: float | None = None,
    grading: float | None = 1.5,
    max_points: int = MAX_BOUNDARY_POINTS,
) -> tuple[Pattern, list[Seam]]:
    """Regularise every piece with seam ends kept as side ends, renumber the seams, then resample
    any seam whose two ranges still differ in vertex count. More than `max_points` boundary points
    in all are refused before any work."""
    check_settings(corner_angle, points_per_side, spacing, grading)
    check_point_budget(sum(estimated_points(p, corner_angle, points_per_side, spacing)
                           for p in pattern.pieces), max_points)
    fatal = [p for p in check_seams(pattern, seams) if p.kind in ("missing", "range", "direction")]
    if fatal:
        raise PatternError(fatal[0].message, item=f"seam {fatal[0].seam}")
    ends: dict[str, set[int]] = {}
    for seam in seams:
        for r in (seam.a, seam.b):
            ends.setdefault(r.piece, set()).update((r.start, r.end))
    pieces = []
    for piece in pattern.pieces:
        keep = tuple(sorted(set(piece.corners) | ends.get(piece.name, set())))
        new, mapping = regularise(piece.with_(corners=keep), corner_angle, points_per_side, spacing, grading,
                                  max_points)
        seams = remap_seams(seams, piece.name, mapping)
        pieces.append(new)
    result = Pattern(pieces, pattern.source, pattern.units)
    for k in range(len(seams)):
        result, seams = resample_seam(result, seams, k)
    return result, seams
