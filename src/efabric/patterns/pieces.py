"""Pattern pieces in metres: outline, holes, grain line, notches, drill holes, internal lines."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from efabric.errors import PatternError


def polygon_area(points: np.ndarray) -> float:
    """Signed area of a closed polygon (shoelace formula), positive when counter-clockwise."""
    p = np.asarray(points, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_perimeter(points: np.ndarray) -> float:
    """Length of a closed polygon's boundary."""
    p = np.asarray(points, dtype=float)
    return float(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1).sum())


@dataclass(frozen=True)
class Piece:
    """One cutting-pattern piece in its own 2D frame, lengths in metres.

    `outline` is a closed polygon (last point not repeated), counter-clockwise.
    `grain` is the warp direction as a unit 2D vector; `corners` are indices of outline
    vertices that must stay vertices (turn points, notches, seam ends).
    `internal_line_names[k]` names `internal_lines[k]` (a DXF label or layer; "" or missing: unnamed).
    """

    name: str
    outline: np.ndarray
    holes: tuple[np.ndarray, ...] = ()
    grain: tuple[float, float] = (0.0, 1.0)
    notches: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    drill_holes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    internal_lines: tuple[np.ndarray, ...] = ()
    mirror_line: np.ndarray | None = None
    grain_line: np.ndarray | None = None
    corners: tuple[int, ...] = ()
    quantity: int = 1
    size: str = ""
    category: str = ""
    annotation: str = ""
    belt_points: tuple[int, ...] = ()
    internal_line_names: tuple[str, ...] = ()

    def __repr__(self) -> str:
        return f"Piece({self.name!r}, {len(self.outline)} outline points, {len(self.holes)} holes)"

    def __post_init__(self) -> None:
        outline = np.asarray(self.outline, dtype=float)
        if outline.ndim != 2 or outline.shape[1] != 2 or len(outline) < 3:
            raise PatternError("outline needs at least 3 points of (x, y)", item=self.name)
        if not np.all(np.isfinite(outline)):
            raise PatternError("outline has non-finite coordinates", item=self.name)
        object.__setattr__(self, "outline", outline)
        object.__setattr__(self, "holes", tuple(np.asarray(h, dtype=float) for h in self.holes))
        g = np.asarray(self.grain, dtype=float)
        n = float(np.linalg.norm(g))
        if not np.isfinite(n) or n == 0.0:
            raise PatternError("grain direction is zero", item=self.name)
        object.__setattr__(self, "grain", (float(g[0] / n), float(g[1] / n)))

    @property
    def area(self) -> float:
        """Area of the outline minus its holes, m^2."""
        return abs(polygon_area(self.outline)) - sum(abs(polygon_area(h)) for h in self.holes)

    @property
    def perimeter(self) -> float:
        """Length of the outline, m."""
        return polygon_perimeter(self.outline)

    @property
    def grain_deg(self) -> float:
        """Angle of the grain (warp) direction from the piece's +x axis, degrees."""
        return float(np.degrees(np.arctan2(self.grain[1], self.grain[0])))

    def with_(self, **changes) -> Piece:
        """A copy with some fields replaced."""
        return replace(self, **changes)


@dataclass
class Pattern:
    """An ordered collection of uniquely named pieces, plus where they came from."""

    pieces: list[Piece] = field(default_factory=list)
    source: str = ""
    units: str = "m"

    def __repr__(self) -> str:
        names = ", ".join(p.name for p in self.pieces)
        return f"Pattern({len(self.pieces)} pieces: {names}{'; ' + self.source if self.source else ''})"

    def names(self) -> list[str]:
        return [p.name for p in self.pieces]

    def piece(self, name: str) -> Piece:
        for p in self.pieces:
            if p.name == name:
                return p
        raise PatternError(f"no piece named {name!r} (pieces: {', '.join(self.names())})")

    def add(self, piece: Piece) -> None:
        if piece.name in self.names():
            raise PatternError("a piece of this name exists already", item=piece.name)
        self.pieces.append(piece)
