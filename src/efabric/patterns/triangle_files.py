"""Shewchuk's Triangle file formats .node, .ele and .poly: readers and writers with exact round trips.

In memory every index is 0-based; `first_index` (0 or 1) records how the file numbers its items
(a file with no items reads back as 0-based).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from efabric.errors import FormatError
from efabric.patterns.mesh import (
    BELT_MARKER,
    HOLE_MARKER,
    OUTLINE_MARKER,
    PieceMesh,
    interior_point,
    loop_segments,
)
from efabric.patterns.pieces import Piece, polygon_area
from efabric.patterns.textfile import read_text


def _empty(cols: int, dtype: type = float) -> np.ndarray:
    return np.zeros((0, cols), dtype=dtype)


@dataclass
class NodeFile:
    """Vertices (n, 2) m, per-vertex attributes (n, k), boundary markers (n,) or None."""

    points: np.ndarray
    attributes: np.ndarray = field(default_factory=lambda: _empty(0))
    markers: np.ndarray | None = None
    first_index: int = 0


@dataclass
class EleFile:
    """Triangles (m, 3 or 6) as 0-based node indices, per-triangle attributes (m, k)."""

    triangles: np.ndarray
    attributes: np.ndarray = field(default_factory=lambda: _empty(0))
    first_index: int = 0


@dataclass
class PolyFile:
    """A planar straight line graph: vertices (possibly none: they come from a .node file), segments
    (s, 2) 0-based with optional markers, hole points (h, 2) and regions (r, 4) = x, y, attribute, area."""

    nodes: NodeFile
    segments: np.ndarray
    segment_markers: np.ndarray | None = None
    holes: np.ndarray = field(default_factory=lambda: _empty(2))
    regions: np.ndarray = field(default_factory=lambda: _empty(4))


class _Lines:
    """Non-blank lines of a Triangle file with '#' comments removed, split into words, with line numbers."""

    def __init__(self, path: str | Path, text: str):
        self.path = path
        self.rows = []
        for number, line in enumerate(text.splitlines(), start=1):
            words = line.split("#", 1)[0].split()
            if words:
                self.rows.append((number, words))
        self.pos = 0

    def error(self, problem: str, number: int | None = None) -> FormatError:
        if number is None:
            number = self.rows[self.pos - 1][0] if self.pos else 1
        return FormatError(problem, path=self.path, item=f"line {number}")

    def next(self, what: str, min_words: int) -> list[str]:
        if self.pos >= len(self.rows):
            raise FormatError(f"file ends before {what}", path=self.path)
        number, words = self.rows[self.pos]
        self.pos += 1
        if len(words) < min_words:
            raise self.error(f"{what}: expected {min_words} numbers, found {len(words)}", number)
        return words

    def ints(self, words: list[str]) -> list[int]:
        try:
            return [int(w) for w in words]
        except ValueError as ex:
            raise self.error(f"expected whole numbers: {ex}") from None

    def floats(self, words: list[str]) -> list[float]:
        try:
            return [float(w) for w in words]
        except ValueError as ex:
            raise self.error(f"expected numbers: {ex}") from None

    def table(self, count: int, width: int, what: str) -> tuple[list[int], list[list[str]]]:
        """`count` rows of `<number> <width values>`: their numbers and value words."""
        numbers, values = [], []
        for _ in range(count):
            words = self.next(what, 1 + width)
            if len(words) != 1 + width:
                raise self.error(f"{what}: expected {1 + width} numbers, found {len(words)}")
            numbers.append(self.ints(words[:1])[0])
            values.append(words[1:])
        return numbers, values

    def check_numbering(self, numbers: list[int], what: str, first: int | None = None) -> int:
        """The first index (0 or 1); items must be numbered consecutively from it."""
        if not numbers:
            return 0 if first is None else first
        start = numbers[0] if first is None else first
        if start not in (0, 1) or numbers != list(range(start, start + len(numbers))):
            raise self.error(f"{what} must be numbered consecutively from 0 or 1")
        return start

    def end(self) -> None:
        if self.pos < len(self.rows):
            raise self.error("unexpected extra content", self.rows[self.pos][0])


def _fmt(x: float) -> str:
    return repr(float(x))


def _read_node_block(lines: _Lines, what: str) -> NodeFile:
    head = lines.ints(lines.next(f"{what} header", 4)[:4])
    n, dim, n_attr, n_mark = head
    if dim != 2:
        raise lines.error(f"dimension must be 2, not {dim}")
    if n < 0 or n_attr < 0 or n_mark not in (0, 1):
        raise lines.error("bad counts: vertices and attributes >= 0, boundary markers 0 or 1")
    numbers, values = lines.table(n, 2 + n_attr + n_mark, "vertex")
    first = lines.check_numbering(numbers, "vertices")
    coords = np.array([lines.floats(v[: 2 + n_attr]) for v in values], dtype=float).reshape(n, 2 + n_attr)
    markers = (
        np.array([lines.ints(v[2 + n_attr :]) for v in values], dtype=int).reshape(n) if n_mark else None
    )
    return NodeFile(coords[:, :2].copy(), coords[:, 2:].copy(), markers, first)


def _node_block(nodes: NodeFile, count: int | None = None) -> list[str]:
    n = len(nodes.points) if count is None else count
    n_attr = nodes.attributes.shape[1]
    has_marks = nodes.markers is not None
    out = [f"{n} 2 {n_attr} {int(has_marks)}"]
    for i in range(n if count is None else 0):
        words = [str(i + nodes.first_index), *map(_fmt, nodes.points[i])]
        words += [_fmt(a) for a in nodes.attributes[i]] if n_attr else []
        words += [str(int(nodes.markers[i]))] if has_marks else []
        out.append(" ".join(words))
    return out


def read_node(path: str | Path) -> NodeFile:
    """Read a Triangle .node file."""
    lines = _Lines(path, read_text(path))
    nodes = _read_node_block(lines, ".node")
    lines.end()
    return nodes


def format_node(nodes: NodeFile) -> str:
    """A .node file's text: `<#vertices> 2 <#attributes> <0|1>`, then `<i> <x> <y> [attrs] [marker]`."""
    return "\n".join(_node_block(nodes)) + "\n"


def read_ele(path: str | Path, first_index: int | None = None) -> EleFile:
    """Read a Triangle .ele file; node numbers are made 0-based using the numbering of its triangles
    (or `first_index`, the numbering of the matching .node file, when given)."""
    lines = _Lines(path, read_text(path))
    m, per, n_attr = lines.ints(lines.next(".ele header", 3)[:3])
    if per not in (3, 6) or m < 0 or n_attr < 0:
        raise lines.error("bad counts: nodes per triangle must be 3 or 6")
    numbers, values = lines.table(m, per + n_attr, "triangle")
    first = lines.check_numbering(numbers, "triangles")
    base = first if first_index is None else first_index
    tri = np.array([lines.ints(v[:per]) for v in values], dtype=int).reshape(m, per) - base
    attr = np.array([lines.floats(v[per:]) for v in values], dtype=float).reshape(m, n_attr)
    lines.end()
    if (tri < 0).any():
        raise FormatError(f"node numbers below the first index {base}", path=path)
    return EleFile(tri, attr, first)


def format_ele(ele: EleFile) -> str:
    """An .ele file's text: `<#triangles> <3|6> <#attributes>`, then `<i> <nodes...> [attrs]`."""
    m, per = ele.triangles.shape
    n_attr = ele.attributes.shape[1]
    out = [f"{m} {per} {n_attr}"]
    for i in range(m):
        words = [str(i + ele.first_index), *(str(int(j) + ele.first_index) for j in ele.triangles[i])]
        words += [_fmt(a) for a in ele.attributes[i]] if n_attr else []
        out.append(" ".join(words))
    return "\n".join(out) + "\n"


def read_poly(path: str | Path) -> PolyFile:
    """Read a Triangle .poly file (its vertex list may be empty: then they live in a .node file)."""
    lines = _Lines(path, read_text(path))
    nodes = _read_node_block(lines, ".poly vertex")
    s, s_mark = lines.ints(lines.next("segment header", 2)[:2])
    if s < 0 or s_mark not in (0, 1):
        raise lines.error("bad counts: segments >= 0, boundary markers 0 or 1")
    numbers, values = lines.table(s, 2 + s_mark, "segment")
    first = lines.check_numbering(numbers, "segments", nodes.first_index if len(nodes.points) else None)
    if not len(nodes.points):
        nodes.first_index = first
    ints = np.array([lines.ints(v) for v in values], dtype=int).reshape(s, 2 + s_mark)
    segments = ints[:, :2] - nodes.first_index
    if (segments < 0).any() or (len(nodes.points) and (segments >= len(nodes.points)).any()):
        raise FormatError("segment names a vertex that does not exist", path=path)
    (h,) = lines.ints(lines.next("hole header", 1)[:1])
    numbers, values = lines.table(h, 2, "hole")
    lines.check_numbering(numbers, "holes", nodes.first_index)
    holes = np.array([lines.floats(v) for v in values], dtype=float).reshape(h, 2)
    regions = _empty(4)
    if lines.pos < len(lines.rows):
        (r,) = lines.ints(lines.next("region header", 1)[:1])
        numbers, values = lines.table(r, 4, "region")
        lines.check_numbering(numbers, "regions", nodes.first_index)
        regions = np.array([lines.floats(v) for v in values], dtype=float).reshape(r, 4)
    lines.end()
    markers = ints[:, 2].copy() if s_mark else None
    return PolyFile(nodes, segments, markers, holes, regions)


def format_poly(poly: PolyFile) -> str:
    """A .poly file's text: vertex block as in .node, `<#segments> <0|1>` and `<i> <a> <b> [marker]`,
    `<#holes>` and `<i> <x> <y>`, then `<#regions>` and `<i> <x> <y> <attribute> <max area>` if any."""
    f = poly.nodes.first_index
    out = _node_block(poly.nodes)
    has_marks = poly.segment_markers is not None
    out.append(f"{len(poly.segments)} {int(has_marks)}")
    for i, (a, b) in enumerate(poly.segments):
        words = [str(i + f), str(int(a) + f), str(int(b) + f)]
        words += [str(int(poly.segment_markers[i]))] if has_marks else []
        out.append(" ".join(words))
    out.append(str(len(poly.holes)))
    out += [" ".join([str(i + f), *map(_fmt, p)]) for i, p in enumerate(poly.holes)]
    if len(poly.regions):
        out.append(str(len(poly.regions)))
        out += [" ".join([str(i + f), *map(_fmt, r)]) for i, r in enumerate(poly.regions)]
    return "\n".join(out) + "\n"


def piece_poly(piece: Piece) -> PolyFile:
    """A piece as a .poly: outline vertices (marker 1) then each hole's (marker 2), loops of segments
    in vertex order, one interior point per hole."""
    loops = [piece.outline, *piece.holes]
    marks = np.concatenate(
        [np.full(len(p), OUTLINE_MARKER if k == 0 else HOLE_MARKER) for k, p in enumerate(loops)]
    )
    segs = loop_segments([len(p) for p in loops])
    holes = np.array([interior_point(h) for h in piece.holes]).reshape(-1, 2)
    return PolyFile(NodeFile(np.vstack(loops), markers=marks), segs, marks.copy(), holes)


def poly_loops(poly: PolyFile, path: str | Path = "") -> list[np.ndarray]:
    """The closed loops of a .poly's segments as vertex-index arrays, each followed from its lowest
    vertex in segment direction; the loop with the largest area comes first."""
    nxt: dict[int, int] = {}
    for a, b in poly.segments.tolist():
        if a in nxt:
            raise FormatError(f"vertex {a + poly.nodes.first_index} starts two segments", path=path)
        nxt[a] = b
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, cur = [], start
        while True:
            loop.append(cur)
            seen.add(cur)
            if cur not in nxt:
                raise FormatError("segments do not form closed loops", path=path)
            cur = nxt[cur]
            if cur == start:
                break
            if cur in seen:
                raise FormatError("segments do not form closed loops", path=path)
        loops.append(np.array(loop))
    loops.sort(key=lambda lp: -abs(polygon_area(poly.nodes.points[lp])))
    return loops


def poly_piece(poly: PolyFile, name: str, path: str | Path = "") -> Piece:
    """The piece a .poly describes: its largest loop is the outline, the other loops are holes."""
    loops = poly_loops(poly, path)
    if not loops:
        raise FormatError("no segments: a piece needs a closed outline", path=path)
    pts = poly.nodes.points
    return Piece(name, pts[loops[0]], holes=tuple(pts[lp] for lp in loops[1:]))


def mesh_files(mesh: PieceMesh) -> tuple[NodeFile, EleFile, PolyFile]:
    """The .1.node (markers 0 interior, 1 outline, 2 hole, 3 belt point), .1.ele and .1.poly
    (boundary segments only, vertices in the .1.node) of a meshed piece."""
    nodes = NodeFile(mesh.vertices, markers=mesh.vertex_markers())
    segs, marks = mesh.segments()
    holes = np.array([interior_point(mesh.vertices[h]) for h in mesh.holes]).reshape(-1, 2)
    return nodes, EleFile(mesh.triangles), PolyFile(NodeFile(_empty(2), markers=None), segs, marks, holes)


def files_mesh(
    name: str, nodes: NodeFile, ele: EleFile, poly: PolyFile, grain: tuple[float, float]
) -> PieceMesh:
    """A PieceMesh from its .1.node/.1.ele/.1.poly: outline and holes from the poly's loops."""
    loops = poly_loops(PolyFile(nodes, poly.segments, poly.segment_markers))
    if not loops:
        raise FormatError("the .1.poly has no boundary segments", item=name)
    markers = nodes.markers if nodes.markers is not None else np.zeros(len(nodes.points), dtype=int)
    return PieceMesh(
        name=name,
        vertices=nodes.points,
        triangles=ele.triangles,
        boundary=loops[0],
        holes=tuple(loops[1:]),
        grain=grain,
        belt=np.flatnonzero(markers == BELT_MARKER),
    )
