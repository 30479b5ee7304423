"""In-memory animated garment: fixed topology plus frames; what .trj/.wvt readers return and exports take."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FIELD_LOCATIONS = ("vertex", "triangle", "frame")


@dataclass(frozen=True)
class Topology:
    """Everything that does not change between frames.

    - triangles (m, 3) int64 vertex indices.
    - piece (n,) int64 index into piece_names: the pattern piece each vertex came from.
    - uv (n, 2) float32: material-frame coordinates in metres (warp = +u).
    - survivor (n,) int64: a vertex eliminated by seaming follows survivor[i]; survivor[i] == i otherwise.
    - fields: name -> location ("vertex", "triangle" or "frame") of each per-frame scalar field.
    """

    triangles: np.ndarray
    piece: np.ndarray
    uv: np.ndarray
    survivor: np.ndarray
    piece_names: tuple[str, ...] = ("cloth",)
    fields: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.piece)
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError(f"triangles must have shape (m, 3), got {self.triangles.shape}")
        if self.uv.shape != (n, 2) or self.survivor.shape != (n,):
            raise ValueError("piece, uv and survivor must all describe the same number of vertices")
        if self.triangles.size and (self.triangles.min() < 0 or self.triangles.max() >= n):
            raise ValueError("a triangle refers to a vertex that does not exist")
        if n and (self.piece.min() < 0 or self.piece.max() >= len(self.piece_names)):
            raise ValueError("a vertex refers to a piece that has no name")
        if n and (self.survivor.min() < 0 or self.survivor.max() >= n):
            raise ValueError("a survivor index refers to a vertex that does not exist")
        if n and np.any(self.survivor[self.survivor] != self.survivor):
            raise ValueError("a survivor is itself eliminated (survivor chains are not allowed)")
        bad = [k for k, loc in self.fields.items() if loc not in FIELD_LOCATIONS]
        if bad:
            raise ValueError(f"field {bad[0]!r} has an unknown location; use one of {FIELD_LOCATIONS}")

    @property
    def n_vertices(self) -> int:
        return len(self.piece)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def seamed_triangles(self) -> np.ndarray:
        """The triangles after seaming (k, 3): eliminated vertices replaced by their survivors,
        those that collapsed dropped; the surface the last frames show."""
        tris = self.survivor[self.triangles]
        keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
        return tris[keep]

    def shows_seamed(self, positions: np.ndarray) -> bool:
        """Whether a frame's positions (n, 3) put every eliminated vertex on its survivor: the frame
        was written after the last merge, and seamed_triangles() is its surface."""
        return bool(np.array_equal(positions, positions[self.survivor]))

    def field_size(self, name: str) -> int:
        """Values per frame of a field: one per vertex, per triangle, or one for the frame."""
        loc = self.fields[name]
        return {"vertex": self.n_vertices, "triangle": self.n_triangles, "frame": 1}[loc]

    @staticmethod
    def plain(triangles: np.ndarray, uv: np.ndarray, fields: dict[str, str] | None = None) -> Topology:
        """A single-piece topology with no eliminated vertices."""
        n = len(uv)
        return Topology(
            triangles=np.asarray(triangles, dtype=np.int64),
            piece=np.zeros(n, dtype=np.int64),
            uv=np.asarray(uv, dtype=np.float32),
            survivor=np.arange(n, dtype=np.int64),
            fields=dict(fields or {}),
        )


@dataclass(frozen=True)
class Animation:
    """A topology with F frames: times (F,) s, positions (F, n, 3) float32 m, fields name -> (F, size)."""

    topology: Topology
    times: np.ndarray
    positions: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        f, n = len(self.times), self.topology.n_vertices
        if self.positions.shape != (f, n, 3):
            raise ValueError(f"positions must have shape ({f}, {n}, 3), got {self.positions.shape}")
        if self.positions.dtype != np.float32:
            raise ValueError("positions must be float32")
        if set(self.fields) != set(self.topology.fields):
            raise ValueError("the fields given do not match the fields the topology declares")
        for name, values in self.fields.items():
            if values.shape != (f, self.topology.field_size(name)):
                raise ValueError(f"field {name!r} must have shape ({f}, {self.topology.field_size(name)})")

    @property
    def n_frames(self) -> int:
        return len(self.times)

    @property
    def n_vertices(self) -> int:
        return self.topology.n_vertices

    @property
    def triangles(self) -> np.ndarray:
        return self.topology.triangles

    def frame_index(self, frame: int) -> int:
        """A frame number, negative counting from the end, checked against the frame count."""
        k = frame + self.n_frames if frame < 0 else frame
        if not 0 <= k < self.n_frames:
            raise IndexError(f"frame {frame} is outside 0..{self.n_frames - 1}")
        return k

    def piece_triangles(self) -> list[tuple[int, str, np.ndarray]]:
        """(piece number, name, its triangles) for every piece that has triangles (piece of corner 0)."""
        tri_piece = self.topology.piece[self.triangles[:, 0]]
        out = [(p, name, self.triangles[tri_piece == p]) for p, name in enumerate(self.topology.piece_names)]
        return [item for item in out if len(item[2])]

    def frame_list(self, frames: list[int] | None) -> list[int]:
        """Checked frame numbers to export: all frames when None; at least one."""
        chosen = list(range(self.n_frames)) if frames is None else [self.frame_index(k) for k in frames]
        if not chosen:
            raise ValueError("the animation has no frames to export")
        return chosen


def raw_float32_bytes(anim: Animation) -> int:
    """Size of the positions alone as float32 xyz: the reference for compression ratios."""
    return anim.n_frames * anim.n_vertices * 12


def max_vertex_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest Euclidean distance between corresponding vertices of two (F, n, 3) arrays, metres."""
    if a.size == 0:
        return 0.0
    return float(np.sqrt(_squared_distances(a, b).max()))


def rms_vertex_error(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean square Euclidean vertex error, metres."""
    if a.size == 0:
        return 0.0
    return float(np.sqrt(_squared_distances(a, b).mean()))


def kg_error(a: np.ndarray, b: np.ndarray) -> float:
    """Karni-Gotsman error in percent: 100 ||A - B||_F / ||A - E(A)||_F, E(A) = per-frame vertex centroid."""
    a64 = np.asarray(a, dtype=np.float64)
    spread = np.sqrt(((a64 - a64.mean(axis=1, keepdims=True)) ** 2).sum())
    return float(100.0 * np.sqrt(_squared_distances(a, b).sum()) / spread) if spread > 0 else 0.0


def _squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return np.einsum("...i,...i->...", d, d)
