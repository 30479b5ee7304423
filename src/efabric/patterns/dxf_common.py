"""What both DXF flavours share: opening a file, unit scales, flattening curves, chaining open
curves end to end into closed loops."""

from __future__ import annotations

import itertools
import logging
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import ezdxf
import numpy as np
from ezdxf.math import arc_angle_span_deg, arc_segment_count

from efabric.errors import PatternError, printable
from efabric.patterns.pieces import polygon_area

UNIT_SCALE = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "inch": 0.0254, "in": 0.0254, "ft": 0.3048}
# $INSUNITS codes (DXF reference) of the units above
INSUNITS = {1: "inch", 2: "ft", 4: "mm", 5: "cm", 6: "m"}
CURVE_TYPES = {"LINE", "ARC", "CIRCLE", "ELLIPSE", "SPLINE", "LWPOLYLINE", "POLYLINE"}
# Resource limits: points one flattened curve may have, and how far from the origin (m) a point
# may lie (10 km: beyond any cutting table; keeps areas and lengths far from float overflow).
MAX_CURVE_POINTS = 100_000
MAX_COORDINATE_M = 1e4


@dataclass(frozen=True)
class Curve:
    """A flattened DXF curve in metres, the entity it came from (for messages) and its layer."""

    points: np.ndarray
    closed: bool
    label: str
    layer: str = ""


class _LogToWarnings(logging.Handler):
    """ezdxf's log records as Python warnings, which the command line holds back until it knows
    whether an error follows (one line either way) instead of printing them before it."""

    def emit(self, record: logging.LogRecord) -> None:
        warnings.warn(f"ezdxf: {record.getMessage()}", stacklevel=2)


class _PrintableRecords(logging.Filter):
    """ezdxf quotes a damaged file's undecodable bytes as lone surrogates; escaped here, before any
    handler (this module's, the application's, a test runner's) has to encode them."""

    def filter(self, record: logging.LogRecord) -> bool:
        record.msg, record.args = printable(record.getMessage()), None
        return True


_EZDXF_LOG = logging.getLogger("ezdxf")
if not any(isinstance(h, _LogToWarnings) for h in _EZDXF_LOG.handlers):
    _EZDXF_LOG.addHandler(_LogToWarnings(logging.WARNING))
if not any(isinstance(f, _PrintableRecords) for f in _EZDXF_LOG.filters):
    _EZDXF_LOG.addFilter(_PrintableRecords())


def open_dxf(path: str | Path) -> ezdxf.document.Drawing:
    """Read a DXF file; any failure becomes one PatternError naming the file."""
    p = Path(path)
    if not p.is_file():
        raise PatternError("no such file", path=path)
    try:
        return ezdxf.readfile(str(p))
    except Exception as exc:  # ezdxf raises many kinds on foreign or truncated input
        text = str(exc).replace(f"File '{p}' is", "it is").strip()
        reason = text.splitlines()[0] if text else type(exc).__name__
        raise PatternError(f"not a readable DXF file ({reason})", path=path) from None


def unit_scale(units: str, path: str | Path) -> float:
    """Metres per file unit for a unit name (mm, cm, m, inch, ft)."""
    try:
        return UNIT_SCALE[units.strip().lower()]
    except KeyError:
        raise PatternError(
            f"unknown units {units!r} (use one of {', '.join(UNIT_SCALE)})", path=path
        ) from None


def layer_of(entity) -> str:
    """An entity's layer name ("0" when a damaged file gives none)."""
    return str(entity.dxf.get("layer", "0"))


def entity_label(entity) -> str:
    """`LINE #1F on layer 1`: how messages name an entity."""
    return f"{entity.dxftype()} #{entity.dxf.get('handle', '?')} on layer {layer_of(entity)}"


def entity_points(entity, tol: float, limit: float = math.inf) -> list:
    """Points along a curve entity in WCS file units, chords within `tol` of the curve.

    Arcs, circles, ellipses and splines are sampled on the exact curve (ezdxf's own flattening);
    polylines are exploded into their lines and bulge arcs; straight segments keep their end points.
    Defining points beyond `limit` file units from the origin, non-finite numbers, a radius <= 0 and
    curves that would need more than MAX_CURVE_POINTS chords are refused before sampling.
    """
    kind = entity.dxftype()
    if kind == "LINE":
        return _bounded([entity.dxf.start, entity.dxf.end], limit)
    if kind in ("ARC", "CIRCLE"):
        _bounded([entity.dxf.center], limit)
        radius = float(entity.dxf.radius)
        if not math.isfinite(radius) or radius <= 0.0:
            raise PatternError(f"radius must be a positive number, got {radius:g}")
        if radius > limit:
            raise PatternError(f"radius {radius:g} is beyond the coordinate limit")
        span = math.tau if kind == "CIRCLE" else math.radians(
            arc_angle_span_deg(float(entity.dxf.start_angle), float(entity.dxf.end_angle)))
        if not math.isfinite(span):
            raise PatternError("arc angles must be finite")
        _check_count(arc_segment_count(radius, span, tol) if span > 0 else 1, radius)
        return list(entity.flattening(sagitta=tol))
    if kind in ("ELLIPSE", "SPLINE"):
        if kind == "ELLIPSE":
            _bounded([entity.dxf.center, entity.dxf.major_axis], limit)
            major = float(np.linalg.norm(tuple(entity.dxf.major_axis)))
            if major > 0:
                _check_count(arc_segment_count(major, math.tau, tol), major)
        else:
            _bounded([*entity.control_points, *entity.fit_points], limit)
        pts = list(itertools.islice(entity.flattening(distance=tol), MAX_CURVE_POINTS + 1))
        if len(pts) > MAX_CURVE_POINTS:
            raise PatternError(f"the curve needs more than {MAX_CURVE_POINTS} points at this chord tolerance")
        return pts
    if kind in ("LWPOLYLINE", "POLYLINE"):
        first = entity.vertices_in_wcs() if kind == "LWPOLYLINE" else entity.points_in_wcs()
        pts: list = [next(iter(first), None)]
        if pts[0] is None:
            return []
        _bounded(pts, limit)
        with np.errstate(all="ignore"):  # a huge bulge overflows to inf, refused below
            parts = list(itertools.islice(entity.virtual_entities(), MAX_CURVE_POINTS + 1))
        if len(parts) > MAX_CURVE_POINTS:
            raise PatternError(f"the polyline has more than {MAX_CURVE_POINTS} segments")
        for part in parts:
            seg = entity_points(part, tol, limit)
            if not seg:
                continue
            # ezdxf explodes a clockwise bulge into a counter-clockwise ARC: walk it backwards
            if seg[-1].distance(pts[-1]) < seg[0].distance(pts[-1]):
                seg = seg[::-1]
            pts.extend(seg[1:])
            if len(pts) > MAX_CURVE_POINTS:
                raise PatternError(f"the polyline needs more than {MAX_CURVE_POINTS} points")
        return pts if len(pts) > 1 else []
    raise PatternError(f"{kind} is not a curve", item=entity_label(entity))


def _bounded(points, limit: float) -> list:
    """`points` (Vec3 or tuples) if all their coordinates are finite and within `limit`."""
    for q in points:
        xyz = tuple(float(c) for c in q)
        if not all(math.isfinite(c) for c in xyz):
            raise PatternError(f"non-finite coordinate in ({', '.join(f'{c:g}' for c in xyz)})")
        if max(abs(c) for c in xyz) > limit:
            raise PatternError(
                f"coordinate ({', '.join(f'{c:g}' for c in xyz)}) in file units lies beyond "
                f"{MAX_COORDINATE_M:g} m from the origin")
    return list(points)


def _check_count(count: int, radius: float) -> None:
    if count > MAX_CURVE_POINTS:
        raise PatternError(
            f"the arc (radius {radius:g}) needs {count} points at this chord tolerance, more than "
            f"{MAX_CURVE_POINTS}; a huge bulge or radius?")


def flatten(entity, scale: float, chord_tolerance: float) -> Curve:
    """Polyline approximation of a curve entity in metres; chords deviate at most `chord_tolerance` m."""
    label = entity_label(entity)
    try:
        raw = entity_points(entity, chord_tolerance / scale, MAX_COORDINATE_M / scale)
        pts = np.array([(v.x, v.y) for v in raw], dtype=float).reshape(-1, 2)
    except PatternError as exc:
        raise PatternError(exc.problem, item=exc.item or label) from None
    except Exception as exc:  # malformed entities fail inside ezdxf in many ways
        raise PatternError(f"cannot read the curve ({exc})", item=label) from None
    if len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise PatternError("curve without usable points", item=label)
    if np.abs(pts).max() * scale > MAX_COORDINATE_M:
        raise PatternError(f"curve reaches beyond {MAX_COORDINATE_M:g} m from the origin", item=label)
    pts = dedupe(pts * scale)
    closed = bool(getattr(entity, "closed", False) or getattr(entity, "is_closed", False))
    closed = closed or entity.dxftype() == "CIRCLE" or (len(pts) > 2 and _same(pts[0], pts[-1], 0.0))
    if closed and len(pts) > 1 and _same(pts[0], pts[-1], 0.0):
        pts = pts[:-1]
    return Curve(pts, closed, label, layer_of(entity))


def _same(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return float(np.hypot(*(a - b))) <= tol


def dedupe(points: np.ndarray, tol: float = 0.0) -> np.ndarray:
    """Points with consecutive repeats (within tol) removed."""
    if len(points) < 2:
        return points
    step = np.hypot(*np.diff(points, axis=0).T)
    return points[np.concatenate([[True], step > tol])]


@dataclass(frozen=True)
class OpenChain:
    """Curves joined end to end that do not close, the error that reports them as a boundary, and
    the layer of the first curve."""

    points: np.ndarray
    error: PatternError
    layer: str = ""


def chain_curves(
    curves: list[Curve], tol: float, path: str | Path, item: str | None = None
) -> tuple[list[np.ndarray], list[OpenChain]]:
    """Closed loops from closed curves plus open curves joined end to end (gaps up to `tol` m), and
    the chains that stay open.

    Open curves are joined greedily at the nearest free end, first at the chain's tail, then at its
    head; an open chain's error names the entity where it stops and the gap.
    """
    loops = [c.points for c in curves if c.closed and len(c.points) >= 3]
    loose = [c for c in curves if not (c.closed and len(c.points) >= 3)]
    chains: list[OpenChain] = []
    while loose:
        first = loose.pop(0)
        chain, last_label, layer = [first.points], first.label, first.layer
        while True:
            head, tail = chain[0][0], chain[-1][-1]
            if _same(head, tail, tol) and sum(len(c) for c in chain) - len(chain) + 1 > 3:
                pts = np.concatenate([chain[0]] + [c[1:] for c in chain[1:]])
                loops.append(dedupe(pts[:-1], 0.0))  # closed, with at least three distinct points
                break
            k, flip, gap = _nearest_end(loose, tail)
            if gap <= tol:
                nxt = loose.pop(k)
                chain.append(nxt.points[::-1] if flip else nxt.points)
                last_label = nxt.label
                continue
            k, flip, head_gap = _nearest_end(loose, head)
            if head_gap <= tol:  # a curve ending (flip) or starting at the head goes in front
                nxt = loose.pop(k)
                chain.insert(0, nxt.points if flip else nxt.points[::-1])
                continue
            gap = min(gap, head_gap, float(np.hypot(*(head - tail))))
            where = f"{tail[0]:.6g}, {tail[1]:.6g} m"
            error = PatternError(
                f"boundary does not close: gap of {gap * 1e3:.4g} mm at ({where}) after {last_label}"
                f" (tolerance {tol * 1e3:.4g} mm)",
                path=path,
                item=item or last_label,
            )
            chains.append(OpenChain(np.concatenate([chain[0]] + [c[1:] for c in chain[1:]]), error, layer))
            break
    return loops, chains


def chain_loops(
    curves: list[Curve], tol: float, path: str | Path, item: str | None = None
) -> list[np.ndarray]:
    """`chain_curves` for curves that must all close: an open chain raises its PatternError."""
    loops, chains = chain_curves(curves, tol, path, item)
    if chains:
        raise chains[0].error
    return loops


def chain_junctions(curves: list[Curve], loop: np.ndarray, tol: float) -> list[int]:
    """Indices of loop vertices where two of the open curves met (Gerber's turn points)."""
    ends = [c.points[[0, -1]] for c in curves if not c.closed]
    if not ends:
        return []
    ends = np.concatenate(ends)
    return snap_indices(loop, ends, tol)


def snap_indices(loop: np.ndarray, points: np.ndarray, tol: float) -> list[int]:
    """Sorted unique indices of the loop vertex nearest each of `points`, for those within `tol`."""
    if len(points) == 0:
        return []
    d = np.hypot(loop[:, None, 0] - points[None, :, 0], loop[:, None, 1] - points[None, :, 1])
    near = d.min(axis=0) <= tol
    return sorted(set(d.argmin(axis=0)[near].tolist()))


def _nearest_end(curves: list[Curve], point: np.ndarray) -> tuple[int, bool, float]:
    """(index, reversed?, distance) of the curve end nearest `point`; distance inf when none."""
    best = (-1, False, np.inf)
    for k, c in enumerate(curves):
        for flip, end in ((False, c.points[0]), (True, c.points[-1])):
            d = float(np.hypot(*(end - point)))
            if d < best[2]:
                best = (k, flip, d)
    return best


def clean_loop(loop: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The loop with vertices closer than `tol` to the previous kept one merged, and without
    out-and-back spikes (a -> b -> a, Gerber's slit notches); returns it and the spike bases.

    Real exports carry sub-tolerance zig-zags that would otherwise make the outline cross itself.
    """
    kept = [loop[0]]
    for q in loop[1:]:
        if not _same(q, kept[-1], tol):
            kept.append(q)
    while len(kept) > 3 and _same(kept[-1], kept[0], tol):
        kept.pop()
    return _remove_spikes(kept, tol)


def _remove_spikes(points: list, tol: float) -> tuple[np.ndarray, np.ndarray]:
    pts = [tuple(q) for q in points]
    bases = []
    i = 0
    while len(pts) > 3 and i < len(pts):
        n = len(pts)
        prev, nxt = np.array(pts[(i - 1) % n]), np.array(pts[(i + 1) % n])
        if _same(prev, nxt, tol):
            bases.append(pts[(i - 1) % n])
            for k in sorted({i % n, (i + 1) % n}, reverse=True):
                del pts[k]
            i = max(i - 2, 0)
        else:
            i += 1
    return np.array(pts, dtype=float), np.array(bases, dtype=float).reshape(-1, 2)


def counter_clockwise(loop: np.ndarray) -> np.ndarray:
    """The loop, reversed if it runs clockwise."""
    return loop if polygon_area(loop) >= 0 else loop[::-1].copy()


def distance_to_loop(point: np.ndarray, loop: np.ndarray) -> float:
    """Distance from a point to the nearest edge of a closed polygon."""
    a = np.asarray(loop, dtype=float)
    ab = np.roll(a, -1, axis=0) - a
    t = np.einsum("ij,ij->i", point - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(t, 0.0, 1.0)
    return float(np.hypot(*(a + t[:, None] * ab - point).T).min())


def points_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule ray casting for each of `points` (n, 2), in blocks of bounded size."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    a, b = poly, np.roll(poly, -1, axis=0)
    inside = np.zeros(len(points), dtype=bool)
    block = max(1, 2**20 // max(len(poly), 1))
    for s in range(0, len(points), block):
        x, y = points[s : s + block, :1], points[s : s + block, 1:]
        straddle = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        inside[s : s + block] = np.count_nonzero(straddle & (x < xc), axis=1) % 2 == 1
    return inside


def point_in_polygon(point: np.ndarray, poly: np.ndarray) -> bool:
    """Even-odd rule ray casting."""
    return bool(points_in_polygon(point, poly)[0])


def loop_inside(inner: np.ndarray, outer: np.ndarray, tol: float) -> bool:
    """Whether every vertex of `inner` lies inside `outer` or within `tol` of its boundary."""
    return all(distance_to_loop(q, outer) <= tol for q in inner[~points_in_polygon(inner, outer)])


def nest(loops: list[np.ndarray], tol: float) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """Group loops into (outline, holes) by the smallest loop wholly enclosing each (within `tol`):
    a loop directly inside an outline is one of its holes; a loop directly inside a hole, or inside
    none, is an outline. Contours that cross each other are separate outlines."""
    order = sorted(range(len(loops)), key=lambda k: -abs(polygon_area(loops[k])))
    loops = [loops[k] for k in order]
    lo = np.array([q.min(axis=0) for q in loops]).reshape(-1, 2)
    hi = np.array([q.max(axis=0) for q in loops]).reshape(-1, 2)
    outlines: dict[int, list[np.ndarray]] = {}
    for k in range(len(loops)):
        boxed = np.flatnonzero(np.all(lo[:k] - tol <= lo[k], axis=1) & np.all(hi[k] <= hi[:k] + tol, axis=1))
        # sorted by area, so the last enclosing loop is the smallest
        parent = next((int(j) for j in boxed[::-1] if loop_inside(loops[k], loops[j], tol)), None)
        if parent is not None and parent in outlines:
            outlines[parent].append(loops[k])
        else:
            outlines[k] = []
    return [(loops[k], holes) for k, holes in outlines.items()]


def drop_duplicate_loops(
    loops: list[np.ndarray], tol: float, path: str | Path, item: str | None = None
) -> list[np.ndarray]:
    """`loops` without contours drawn twice: a loop whose every vertex lies within `tol` of an earlier
    loop of the same area (and the other way round) is dropped with a warning naming both.

    Left in, a copy would nest inside its original as a hole and leave a 0 m^2 piece."""
    import warnings

    areas = [abs(polygon_area(q)) for q in loops]
    order = sorted(range(len(loops)), key=lambda k: areas[k])
    dropped: set[int] = set()
    for pos, k in enumerate(order):
        if k in dropped:
            continue
        for j in order[pos + 1:]:
            if areas[j] - areas[k] > 1e-6 * max(areas[k], 1e-300) + tol * _perimeter(loops[k]):
                break
            if j not in dropped and _same_loop(loops[k], loops[j], tol):
                dropped.add(max(j, k))
                first, copy = sorted((j, k))
                where = f"{item}: " if item else ""
                warnings.warn(
                    f"{path}: {where}contour {copy + 1} is drawn twice (the same as contour {first + 1});"
                    " the copy is ignored", stacklevel=3)
                if copy == k:
                    break
    return [q for k, q in enumerate(loops) if k not in dropped]


def _perimeter(loop: np.ndarray) -> float:
    return float(np.hypot(*(np.roll(loop, -1, axis=0) - loop).T).sum())


def _same_loop(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    if np.abs(a.min(axis=0) - b.min(axis=0)).max() > tol or np.abs(a.max(axis=0) - b.max(axis=0)).max() > tol:
        return False
    return all(distance_to_loop(q, b) <= tol for q in a) and all(distance_to_loop(q, a) <= tol for q in b)


def check_net_area(name: str, outline: np.ndarray, holes: list[np.ndarray], path: str | Path) -> None:
    """PatternError when the holes cover the whole piece (a net area of 0 m^2 or less)."""
    gross = abs(polygon_area(outline))
    net = gross - sum(abs(polygon_area(h)) for h in holes)
    if holes and net <= 1e-6 * gross:
        raise PatternError(
            f"its holes cover the whole piece (net area {net:.3g} m^2 of {gross:.3g} m^2)",
            path=path, item=name)
