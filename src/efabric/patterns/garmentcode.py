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


def edge_curve(start: np.ndarray, end: np.ndarray, curvature, absolute: bool, where: str, path) -> np.ndarray:
    """Dense points of one edge from start to end (both included), panel units."""
    if curvature is None:
        return np.array([start, end])
    if isinstance(curvature, dict):
        kind, params = curvature.get("type"), curvature.get("params")
    else:  # Garment-Pattern-Generator: a bare [t, s] quadratic control point
        kind, params = "quadratic", [curvature]
    try:
        if kind == "circle":
            radius, large, right = params
            return _arc(start, end, float(radius), bool(large), bool(right), np.linspace(0.0, 1.0, DENSE + 1))
        ctrl = [np.asarray(p, dtype=float) if absolute else _relative(start, end, p) for p in params]
        if (kind, len(ctrl)) in (("quadratic", 1), ("cubic", 2)):
            return bezier(np.array([start, *ctrl, end]), DENSE + 1)
    except (TypeError, ValueError, IndexError):
        pass
    raise PatternError(f"unsupported curvature {curvature!r}", path=path, item=where)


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


def _load(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PatternError(f"cannot read the file ({exc.__class__.__name__})", path=path) from None
    try:
        spec = json.loads(text)
    except json.JSONDecodeError:
        try:
            spec = json.loads(strip_comments(text))
        except json.JSONDecodeError as exc:
            raise PatternError(f"not JSON (line {exc.lineno}: {exc.msg})", path=path) from None
    if not isinstance(spec, dict) or not isinstance(spec.get("pattern"), dict):
        raise PatternError("no `pattern` object: not a GarmentCode specification", path=path)
    panels = spec["pattern"].get("panels")
    if not isinstance(panels, dict) or not panels:
        raise PatternError("`pattern.panels` is missing or empty", path=path)
    return spec


def _panel_edges(name: str, panel: dict, absolute: bool, scale: float, path) -> list[np.ndarray]:
    """Dense metre points of each edge of a panel, checked to form one closed loop."""
    try:
        verts = np.asarray(panel["vertices"], dtype=float)
        edges = panel["edges"]
        ends = [(int(e["endpoints"][0]), int(e["endpoints"][1])) for e in edges]
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise PatternError(
            f"malformed panel ({exc.__class__.__name__}: {exc})", path=path, item=name
        ) from None
    if verts.ndim != 2 or verts.shape[1] != 2 or len(ends) < 2 or not np.all(np.isfinite(verts)):
        raise PatternError("a panel needs finite 2D vertices and at least two edges", path=path, item=name)
    for k, (a, b) in enumerate(ends):
        if not (0 <= a < len(verts) and 0 <= b < len(verts)):
            raise PatternError(f"edge {k} names a missing vertex", path=path, item=name)
        if b != ends[(k + 1) % len(ends)][0]:
            raise PatternError(
                f"edge {k} does not end where edge {(k + 1) % len(ends)} starts", path=path, item=name
            )
    return [
        edge_curve(verts[a], verts[b], e.get("curvature"), absolute, f"{name} edge {k}", path) * scale
        for k, ((a, b), e) in enumerate(zip(ends, edges, strict=True))
    ]


def load_garmentcode(path: str | Path, *, chord_tolerance: float = 0.5e-3) -> GarmentSpec:
    """Pieces (metres, CCW), seams and placements from a GarmentCode JSON specification.

    Curved edges are cut into equal-length chords within `chord_tolerance`; the two edges of a
    stitch get the same number of chords, so every seam's ranges have equal vertex counts.
    """
    path = Path(path)
    spec = _load(path)
    props = spec.get("properties") or {}
    if not isinstance(props, dict):
        raise PatternError("`properties` must be an object", path=path)
    try:
        per_m = float(props.get("units_in_meter", 100))
    except (TypeError, ValueError):
        per_m = math.nan
    if not (math.isfinite(per_m) and per_m > 0):
        raise PatternError("`properties.units_in_meter` must be a positive number", path=path)
    scale = 1.0 / per_m
    absolute = props.get("curvature_coords", "relative") == "absolute"
    panels: dict = spec["pattern"]["panels"]
    stitches = spec["pattern"].get("stitches", []) or []
    dense = {name: _panel_edges(name, panel, absolute, scale, path) for name, panel in panels.items()}
    counts = {name: [segments_needed(d, chord_tolerance) for d in ds] for name, ds in dense.items()}
    pairs = [_stitch_ends(s, k, dense, path) for k, s in enumerate(stitches)]
    for (pa, ea), (pb, eb), _ in pairs:
        counts[pa][ea] = counts[pb][eb] = max(counts[pa][ea], counts[pb][eb])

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
        placements[name] = Placement(
            tuple(v * scale for v in _vector3(panel, "translation", name, path)),
            _vector3(panel, "rotation", name, path),
        )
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
    value = panel.get(key, (0.0, 0.0, 0.0))
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise PatternError(f"`{key}` must be three numbers, got {value!r}", path=path, item=name) from None
    return x, y, z


def _stitch_ends(stitch, k: int, dense: dict, path) -> tuple[tuple[str, int], tuple[str, int], bool]:
    """The two (panel, edge) sides of a stitch and whether it is "right_wrong" (a third entry)."""
    item = f"stitch {k}"
    flip = isinstance(stitch, list) and len(stitch) == 3 and isinstance(stitch[2], str)
    if flip and stitch[2] != RIGHT_WRONG:
        raise PatternError(f"unknown stitch flag {stitch[2]!r} (GarmentCode knows {RIGHT_WRONG!r})",
                           path=path, item=item)
    try:
        ends = [(str(side["panel"]), int(side["edge"])) for side in (stitch[:2] if flip else stitch)]
    except (KeyError, TypeError, ValueError) as exc:
        raise PatternError(f"malformed stitch ({exc})", path=path, item=item) from None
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
