"""GarmentCode / Garment-Pattern-Generator JSON specifications: panels with straight, Bezier and
circular-arc edges, stitches between edges, and each panel's 3D placement.

Format: Korosteleva et al., pygarment (`pattern.panels`, `pattern.stitches`, `properties.units_in_meter`);
see docs/formats.md. A relative control point is start + t (end - start) + s perp(end - start),
perp(x, y) = (-y, x).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from efabric.errors import PatternError
from efabric.patterns.pieces import Pattern, Piece, polygon_area
from efabric.patterns.polyline import bezier, resample
from efabric.patterns.seams import BoundaryRange, Seam
from efabric.patterns.validate import check_outline

DENSE = 256  # samples per curved edge before resampling by arc length
RIGHT_WRONG = "right_wrong"  # a stitch's optional third entry: start meets start

# What a specification may hold, at most (a real one: tens of panels, a few hundred edges).
MAX_FILE_BYTES = 64 * 2**20
MAX_DEPTH = 64  # JSON nesting
MAX_PANELS = 1000
MAX_EDGES = 20_000  # in all panels
MAX_VERTICES = 10_000  # in one panel
MAX_STITCHES = 20_000
MAX_POINTS = 200_000  # outline points after sampling the curves, in all panels
MAX_PANEL_SIZE_M = 100.0  # a panel's extent, and its translation from the origin
MAX_CONTROL = 100.0  # control points within this many panel sizes of the panel
MAX_ROTATION_DEG = 1e4
UNITS_IN_METER = (1e-3, 1e6)  # 1 unit = 1 km ... 1 um


@dataclass(frozen=True)
class Placement:
    """Where a panel's 2D frame sits in 3D: x3 = R (x, y, 0) + translation, metres.

    R is GarmentCode's `rotation`, XYZ Euler angles in degrees applied about the fixed x, then y,
    then z axes (Maya's XYZ order; scipy "xyz").
    """

    translation: tuple[float, float, float]
    rotation_deg: tuple[float, float, float]

    def matrix(self) -> np.ndarray:
        """The 3x3 rotation."""
        return Rotation.from_euler("xyz", self.rotation_deg, degrees=True).as_matrix()

    def to_3d(self, points: np.ndarray) -> np.ndarray:
        """(n, 2) panel points -> (n, 3) world points, metres."""
        p = np.asarray(points, dtype=float)
        flat = np.column_stack([p, np.zeros(len(p))])
        return flat @ self.matrix().T + np.asarray(self.translation)


@dataclass
class GarmentSpec:
    """A GarmentCode pattern: pieces, seams from stitches, placements and the spec's labels.

    `edges[panel][k]` is the outline range of the panel's edge k, walking from its start to its end.
    """

    pattern: Pattern
    seams: list[Seam]
    placements: dict[str, Placement]
    edges: dict[str, list[BoundaryRange]]
    panel_labels: dict[str, str] = field(default_factory=dict)
    edge_labels: dict[str, dict[int, str]] = field(default_factory=dict)


def strip_comments(text: str) -> str:
    """JSON text without `//` line comments outside strings (the commented template spec uses them)."""
    out, i, in_str = [], 0, False
    while i < len(text):
        ch = text[i]
        if in_str:
            out.append(ch)
            if ch == "\\":
                out.append(text[i + 1 : i + 2])
                i += 1
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
            out.append(ch)
        elif text.startswith("//", i):
            j = text.find("\n", i)
            i = len(text) if j < 0 else j
            continue
        else:
            out.append(ch)
        i += 1
    return "".join(out)


def _relative(start: np.ndarray, end: np.ndarray, rel) -> np.ndarray:
    d = end - start
    return start + float(rel[0]) * d + float(rel[1]) * np.array([-d[1], d[0]])


def _arc(
    start: np.ndarray, end: np.ndarray, radius: float, large: bool, right: bool, t: np.ndarray
) -> np.ndarray:
    """Points of the circular arc from start to end (SVG-style flags: `right` = bulges to the right of
    start -> end; `large` = the longer of the two arcs) at fractions t of its sweep."""
    chord = end - start
    L = float(np.hypot(*chord))
    r = max(float(radius), 0.5 * L)
    bulge = np.array([chord[1], -chord[0]]) / L * (1.0 if right else -1.0)
    h = math.sqrt(max(r * r - 0.25 * L * L, 0.0))
    centre = 0.5 * (start + end) + (h if large else -h) * bulge
    a0 = math.atan2(*(start - centre)[::-1])
    a1 = math.atan2(*(end - centre)[::-1])
    am = math.atan2(*bulge[::-1])
    ccw = (a1 - a0) % (2 * math.pi)
    sweep = ccw if (am - a0) % (2 * math.pi) <= ccw else ccw - 2 * math.pi
    ang = a0 + sweep * t
    return centre + r * np.column_stack([np.cos(ang), np.sin(ang)])


def edge_curve(start: np.ndarray, end: np.ndarray, curvature, absolute: bool, where: str, path,
               size: float | None = None) -> np.ndarray:
    """Dense points of one edge from start to end (both included), panel units.

    `size` (the panel's extent) bounds radii and control points: a radius up to 1e6 sizes, control
    points within MAX_CONTROL sizes of the edge."""
    if curvature is None:
        return np.array([start, end])
    chord = float(np.hypot(*(end - start)))
    size = max(size or chord, chord)
    if isinstance(curvature, dict):
        kind, params = curvature.get("type"), curvature.get("params")
    elif isinstance(curvature, list):  # Garment-Pattern-Generator: a bare [t, s] quadratic control point
        kind, params = "quadratic", [curvature]
    else:
        raise PatternError(f"unsupported curvature {_short(curvature)}", path=path, item=where)
    if kind == "circle":
        if not (isinstance(params, list) and len(params) == 3 and _is_number(params[0])
                and all(isinstance(f, bool) or f in (0, 1) for f in params[1:])):
            raise PatternError(f"a circle curvature is [radius, large_arc, right], got {_short(params)}",
                               path=path, item=where)
        radius = float(params[0])
        if not 0.0 < radius <= 1e6 * size:
            raise PatternError(f"circle radius {radius:g} must be > 0 and at most 1e6 times the panel size",
                               path=path, item=where)
        return _arc(start, end, radius, bool(params[1]), bool(params[2]), np.linspace(0.0, 1.0, DENSE + 1))
    wanted = {"quadratic": 1, "cubic": 2}.get(kind) if isinstance(kind, str) else None
    if wanted is not None and isinstance(params, list) and len(params) == wanted:
        pts = [_point(p, "a control point", where, path) for p in params]
        ctrl = [p if absolute else _relative(start, end, p) for p in pts]
        mid = 0.5 * (start + end)
        if any(float(np.hypot(*(c - mid))) > MAX_CONTROL * size for c in ctrl):
            raise PatternError(f"control point {_short(params)} lies over {MAX_CONTROL:g} panel sizes away",
                               path=path, item=where)
        return bezier(np.array([start, *ctrl, end]), DENSE + 1)
    raise PatternError(f"unsupported curvature {_short(curvature)}", path=path, item=where)


def segments_needed(dense: np.ndarray, tol: float) -> int:
    """Equal-arc-length segments that keep the chord error (sagitta k d^2 / 8) below tol."""
    step = np.diff(dense, axis=0)
    ds = np.hypot(*step.T)
    length = float(ds.sum())
    if len(dense) <= 2 or length == 0.0:
        return 1
    heading = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    kappa = float(
        np.max(np.abs(np.diff(heading)) / np.maximum(0.5 * (ds[1:] + ds[:-1]), 1e-300), initial=0.0)
    )
    if kappa == 0.0:
        return 1
    return max(1, math.ceil(length / math.sqrt(8.0 * tol / kappa)))


def _no_constant(name: str):
    raise ValueError(f"{name} is not a finite number")


def _parse(text: str, path: Path):
    """json.loads refusing NaN/Infinity; nesting too deep for the parser is a PatternError."""
    try:
        return json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise PatternError(f"JSON nested deeper than {MAX_DEPTH} levels", path=path) from None
    except ValueError as exc:
        if not isinstance(exc, json.JSONDecodeError):
            raise PatternError(f"not a valid specification ({exc})", path=path) from None
        raise


def _load(path: Path) -> dict:
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise PatternError(f"file of {size / 2**20:.0f} MiB, more than {MAX_FILE_BYTES >> 20} MiB",
                               path=path)
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PatternError(f"cannot read the file ({exc.__class__.__name__})", path=path) from None
    try:
        spec = _parse(text, path)
    except json.JSONDecodeError:
        try:
            spec = _parse(strip_comments(text), path)
        except json.JSONDecodeError as exc:
            raise PatternError(f"not JSON (line {exc.lineno}: {exc.msg})", path=path) from None
    _check_numbers(spec, path)
    if not isinstance(spec, dict) or not isinstance(spec.get("pattern"), dict):
        raise PatternError("no `pattern` object: not a GarmentCode specification", path=path)
    panels = spec["pattern"].get("panels")
    if not isinstance(panels, dict) or not panels:
        raise PatternError("`pattern.panels` is missing or empty", path=path)
    if len(panels) > MAX_PANELS:
        raise PatternError(f"{len(panels)} panels, more than {MAX_PANELS}", path=path)
    stitches = spec["pattern"].get("stitches")
    if stitches is not None and not isinstance(stitches, list):
        raise PatternError("`pattern.stitches` must be a list", path=path)
    if stitches and len(stitches) > MAX_STITCHES:
        raise PatternError(f"{len(stitches)} stitches, more than {MAX_STITCHES}", path=path)
    edges = 0
    for name, panel in panels.items():
        if not name.strip():
            raise PatternError("a panel has an empty name", path=path)
        if not isinstance(panel, dict):
            raise PatternError("a panel must be an object", path=path, item=name)
        edges += len(panel.get("edges") or ()) if isinstance(panel.get("edges"), list) else 0
    if edges > MAX_EDGES:
        raise PatternError(f"{edges} edges, more than {MAX_EDGES}", path=path)
    return spec


def _check_numbers(spec, path: Path) -> None:
    """Every number in the specification finite (1e400 parses to inf; huge integers overflow)."""
    stack = [(spec, "", 0)]
    while stack:
        value, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise PatternError(f"JSON nested deeper than {MAX_DEPTH} levels", path=path,
                               item=where if len(where) < 40 else where[:37] + "...")
        if isinstance(value, dict):
            stack.extend((v, f"{where}.{k}" if where else str(k), depth + 1) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value))
        elif isinstance(value, float) and not math.isfinite(value):
            raise PatternError("not a finite number", path=path, item=where)
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**53:
            raise PatternError(f"integer {value:.3g} is out of range", path=path, item=where)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _is_index(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _point(value, what: str, where: str, path) -> np.ndarray:
    """Two finite numbers."""
    if not (isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value)):
        raise PatternError(f"{what} must be two numbers, got {_short(value)}", path=path, item=where)
    return np.array(value, dtype=float)


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _panel_edges(name: str, panel: dict, absolute: bool, scale: float, path) -> list[np.ndarray]:
    """Dense metre points of each edge of a panel, checked to form one closed loop."""
    raw_verts, edges = panel.get("vertices"), panel.get("edges")
    if not isinstance(raw_verts, list) or not isinstance(edges, list):
        raise PatternError("a panel needs `vertices` and `edges` lists", path=path, item=name)
    if len(raw_verts) > MAX_VERTICES:
        raise PatternError(f"{len(raw_verts)} vertices, more than {MAX_VERTICES}", path=path, item=name)
    verts = np.array([_point(v, f"vertex {i}", name, path) for i, v in enumerate(raw_verts)]).reshape(-1, 2)
    if len(edges) < 2:
        raise PatternError("a panel needs at least two edges", path=path, item=name)
    size = float(np.ptp(verts, axis=0).max()) if len(verts) else 0.0
    if size * scale > MAX_PANEL_SIZE_M:
        raise PatternError(f"the panel is {size * scale:.3g} m across, more than {MAX_PANEL_SIZE_M:g} m",
                           path=path, item=name)
    if np.abs(verts).max(initial=0.0) * scale > 10 * MAX_PANEL_SIZE_M:
        raise PatternError("vertices lie too far from the panel origin", path=path, item=name)
    ends = []
    for k, e in enumerate(edges):
        ep = e.get("endpoints") if isinstance(e, dict) else None
        if not (isinstance(ep, list) and len(ep) == 2 and all(_is_index(v) for v in ep)):
            raise PatternError(f"edge {k}: `endpoints` must be two vertex indices, got {_short(ep)}",
                               path=path, item=name)
        a, b = ep
        if not (0 <= a < len(verts) and 0 <= b < len(verts)):
            raise PatternError(f"edge {k} names a missing vertex ({a}, {b}; the panel has {len(verts)})",
                               path=path, item=name)
        if a == b or not np.any(verts[a] != verts[b]):
            raise PatternError(f"edge {k} has zero length (vertices {a} and {b})", path=path, item=name)
        ends.append((a, b))
    for k, (_, b) in enumerate(ends):
        if b != ends[(k + 1) % len(ends)][0]:
            raise PatternError(
                f"edge {k} does not end where edge {(k + 1) % len(ends)} starts", path=path, item=name
            )
    return [
        edge_curve(verts[a], verts[b], e.get("curvature"), absolute, f"{name} edge {k}", path, size) * scale
        for k, ((a, b), e) in enumerate(zip(ends, edges, strict=True))
    ]


def load_garmentcode(path: str | Path, *, chord_tolerance: float = 0.5e-3) -> GarmentSpec:
    """Pieces (metres, CCW), seams and placements from a GarmentCode JSON specification.

    Curved edges are cut into equal-length chords within `chord_tolerance`; the two edges of a
    stitch get the same number of chords, so every seam's ranges have equal vertex counts.
    """
    path = Path(path)
    if not (isinstance(chord_tolerance, int | float) and 0.0 < chord_tolerance < math.inf):
        raise PatternError(f"chord tolerance must be a finite number > 0 m, got {chord_tolerance!r}",
                           path=path)
    spec = _load(path)
    props = spec.get("properties") or {}
    if not isinstance(props, dict):
        raise PatternError("`properties` must be an object", path=path)
    raw = props.get("units_in_meter", 100)
    per_m = float(raw) if _is_number(raw) else math.nan
    if not (math.isfinite(per_m) and UNITS_IN_METER[0] <= per_m <= UNITS_IN_METER[1]):
        raise PatternError("`properties.units_in_meter` must be a positive number from "
                           f"{UNITS_IN_METER[0]:g} to "
                           f"{UNITS_IN_METER[1]:g}, got {_short(raw)}", path=path)
    scale = 1.0 / per_m
    absolute = props.get("curvature_coords", "relative") == "absolute"
    panels: dict = spec["pattern"]["panels"]
    stitches = spec["pattern"].get("stitches", []) or []
    dense = {name: _panel_edges(name, panel, absolute, scale, path) for name, panel in panels.items()}
    counts = {name: [segments_needed(d, chord_tolerance) for d in ds] for name, ds in dense.items()}
    pairs = [_stitch_ends(s, k, dense, path) for k, s in enumerate(stitches)]
    seen: dict[frozenset, int] = {}
    for k, (a, b, _) in enumerate(pairs):
        if a == b:
            raise PatternError(f"edge {a[1]} of panel {a[0]!r} is stitched to itself", path=path,
                               item=f"stitch {k}")
        key = frozenset((a, b))
        if key in seen:
            raise PatternError(f"the same edges as stitch {seen[key]} ({a[0]}.{a[1]} - {b[0]}.{b[1]})",
                               path=path, item=f"stitch {k}")
        seen[key] = k
    for (pa, ea), (pb, eb), _ in pairs:
        counts[pa][ea] = counts[pb][eb] = max(counts[pa][ea], counts[pb][eb])
    total = sum(sum(c) for c in counts.values())
    if total > MAX_POINTS:
        raise PatternError(f"sampling the curves within {chord_tolerance:g} m would make {total} outline "
                           f"points, more than {MAX_POINTS}", path=path)

    pattern = Pattern(source=str(path), units="cm" if per_m == 100 else f"1/{per_m:g} m")
    edges: dict[str, list[BoundaryRange]] = {}
    placements: dict[str, Placement] = {}
    for name, panel in panels.items():
        pieces = [resample(d, n) for d, n in zip(dense[name], counts[name], strict=True)]
        starts = np.cumsum([0] + [len(p) - 1 for p in pieces])
        outline = np.concatenate([p[:-1] for p in pieces])
        n = len(outline)
        ranges = [BoundaryRange(name, int(starts[k]), int(starts[k + 1] % n), 1) for k in range(len(pieces))]
        corners = [int(s) for s in starts[:-1]]
        if polygon_area(outline) < 0:  # clockwise panel: reverse the outline, walk ranges backwards
            outline = outline[::-1].copy()
            ranges = [BoundaryRange(name, n - 1 - r.start, n - 1 - r.end, -1) for r in ranges]
            corners = [n - 1 - c for c in corners]
        check_outline(name, outline, path)
        pattern.add(Piece(name=name, outline=outline, corners=tuple(sorted(corners))))
        edges[name] = ranges
        translation = tuple(v * scale for v in _vector3(panel, "translation", name, path))
        if max(abs(v) for v in translation) > MAX_PANEL_SIZE_M:
            raise PatternError(f"`translation` is over {MAX_PANEL_SIZE_M:g} m from the origin", path=path,
                               item=name)
        placements[name] = Placement(translation, _vector3(panel, "rotation", name, path))
    seams = []
    for (pa, ea), (pb, eb), right_wrong in pairs:
        rb = edges[pb][eb]
        # GarmentCode's default joins the right sides of the fabric: the end of the first edge
        # meets the start of the second; a "right_wrong" stitch joins start to start
        if not right_wrong:
            rb = BoundaryRange(pb, rb.end, rb.start, -rb.direction)
        seams.append(Seam(edges[pa][ea], rb, name=f"{pa}.{ea}-{pb}.{eb}"))
    return GarmentSpec(
        pattern=pattern,
        seams=seams,
        placements=placements,
        edges=edges,
        panel_labels={k: str(p["label"]) for k, p in panels.items() if "label" in p},
        edge_labels={
            k: {i: str(e["label"]) for i, e in enumerate(p["edges"]) if "label" in e}
            for k, p in panels.items()
        },
    )


def _vector3(panel: dict, key: str, name: str, path) -> tuple[float, float, float]:
    """A panel's `translation` or `rotation`: three numbers, zeros when absent."""
    value = panel.get(key, [0.0, 0.0, 0.0])
    if not (isinstance(value, list) and len(value) == 3 and all(_is_number(v) for v in value)):
        raise PatternError(f"`{key}` must be three numbers, got {_short(value)}", path=path, item=name)
    x, y, z = (float(v) for v in value)
    if key == "rotation" and max(abs(x), abs(y), abs(z)) > MAX_ROTATION_DEG:
        raise PatternError(f"`rotation` beyond {MAX_ROTATION_DEG:g} degrees: {_short(value)}",
                           path=path, item=name)
    return x, y, z


def _stitch_ends(stitch, k: int, dense: dict, path) -> tuple[tuple[str, int], tuple[str, int], bool]:
    """The two (panel, edge) sides of a stitch and whether it is "right_wrong" (a third entry)."""
    item = f"stitch {k}"
    flip = isinstance(stitch, list) and len(stitch) == 3 and isinstance(stitch[2], str)
    if flip and stitch[2] != RIGHT_WRONG:
        raise PatternError(f"unknown stitch flag {stitch[2]!r} (GarmentCode knows {RIGHT_WRONG!r})",
                           path=path, item=item)
    if not isinstance(stitch, list):
        raise PatternError(f"a stitch is a list of two sides, got {_short(stitch)}", path=path, item=item)
    ends = []
    for side in stitch[:2] if flip else stitch:
        if not (isinstance(side, dict) and isinstance(side.get("panel"), str)
                and _is_index(side.get("edge"))):
            raise PatternError(f"a stitch side is {{\"panel\": name, \"edge\": index}}, got {_short(side)}",
                               path=path, item=item)
        ends.append((side["panel"], side["edge"]))
    if len(ends) != 2:
        raise PatternError(f"a stitch joins two edges, this one has {len(ends)}", path=path, item=item)
    for panel, edge in ends:
        if panel not in dense:
            raise PatternError(f"no panel named {panel!r}", path=path, item=item)
        if not 0 <= edge < len(dense[panel]):
            raise PatternError(f"panel {panel!r} has no edge {edge}", path=path, item=item)
    return ends[0], ends[1], flip


def read_garmentcode(path: str | Path, *, chord_tolerance: float = 0.5e-3) -> tuple[Pattern, list[Seam]]:
    """Pieces and seams of a GarmentCode JSON specification (placements: `load_garmentcode`)."""
    spec = load_garmentcode(path, chord_tolerance=chord_tolerance)
    return spec.pattern, spec.seams
