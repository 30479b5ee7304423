"""Pictures of pattern pieces laid out side by side: outlines or meshes, holes, grain arrows, names,
seams (coloured ranges with lines joining paired vertices) and belt points; optionally outline
vertex numbers and notches, to read seam ranges off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from efabric.patterns.mesh import PieceMesh
from efabric.patterns.pieces import Pattern, Piece
from efabric.patterns.seams import Seam, range_points

MAX_LEGEND = 12  # seams named in the legend; more would hide the pieces


def layout(pattern: Pattern, gap: float = 0.05) -> dict[str, np.ndarray]:
    """Offset (m) of each piece so the pieces sit in rows, left to right, rows about 1.6 times as
    wide as the square root of the pieces' total bounding-box area."""
    boxes = [(p.outline.min(axis=0), p.outline.max(axis=0)) for p in pattern.pieces]
    sizes = [hi - lo for lo, hi in boxes]
    row_width = max([1.6 * float(np.sqrt(sum(w * h for w, h in sizes)))] + [float(w) for w, _ in sizes])
    offsets, x, y, row_height = {}, 0.0, 0.0, 0.0
    for p, (lo, _), (w, h) in zip(pattern.pieces, boxes, sizes, strict=True):
        if x > 0 and x + w > row_width:
            x, y, row_height = 0.0, y - row_height - gap, 0.0
        offsets[p.name] = np.array([x - lo[0], y - h - lo[1]])
        x += w + gap
        row_height = max(row_height, float(h))
    return offsets


def plot_pattern(
    pattern: Pattern,
    meshes: dict[str, PieceMesh] | None = None,
    seams: list[Seam] | None = None,
    title: str = "",
    pairs_every: int = 4,
    indices: bool = False,
    notches: dict[str, np.ndarray] | None = None,
) -> Figure:
    """A figure of the pieces (meshes where given), each seam in its own colour with every
    `pairs_every`-th vertex pair joined by a thin line; with `indices`, outline vertex numbers
    (`label_vertices`: corners always, every k-th vertex elsewhere) and `notches[piece]` (k, 2)
    drawn as small triangles."""
    meshes = meshes or {}
    offsets = layout(pattern)
    placed = [p.outline + offsets[p.name] for p in pattern.pieces] or [np.zeros((1, 2))]
    extent = np.ptp(np.vstack(placed), axis=0) + 0.1
    aspect = float(extent[0] / extent[1])
    scale = 1.6 if indices else 1.0  # room for the numbers
    width, height = min(16.0, 2.0 + 8.0 * aspect), 8.0 if aspect < 1.75 else 2.0 + 14.0 / aspect
    fig = Figure(figsize=(scale * width, scale * height), dpi=110)
    ax = fig.add_subplot()
    for p in pattern.pieces:
        o = offsets[p.name]
        if p.name in meshes:
            m = meshes[p.name]
            v = m.vertices + o
            ax.triplot(v[:, 0], v[:, 1], m.triangles, color="0.65", lw=0.3)
        for loop in (p.outline, *p.holes):
            closed = np.vstack([loop, loop[:1]]) + o
            ax.plot(closed[:, 0], closed[:, 1], color="k", lw=0.9)
        c = p.outline.mean(axis=0) + o
        arrow = 0.3 * float(np.ptp(p.outline @ np.asarray(p.grain))) * np.asarray(p.grain)
        ax.annotate("", xy=c + arrow, xytext=c - arrow, arrowprops={"arrowstyle": "<->", "color": "tab:blue"})
        ax.text(c[0], c[1], f" {p.name}", fontsize=8, color="tab:blue")
        if p.belt_points:
            b = p.outline[list(p.belt_points)] + o
            ax.plot(b[:, 0], b[:, 1], "o", ms=2.5, color="tab:red", label=None)
    if indices:
        gap = float(max(extent)) / (70.0 * scale) * 1.6
        for p in pattern.pieces:
            _draw_indices(ax, p, offsets[p.name], gap)
    for name, points in (notches or {}).items():
        if name in offsets and len(points):
            q = np.asarray(points, dtype=float).reshape(-1, 2) + offsets[name]
            ax.plot(q[:, 0], q[:, 1], "v", ms=4, color="tab:green", zorder=4)
    colours = [f"C{k % 10}" for k in range(len(seams or []))]
    for seam, colour in zip(seams or [], colours, strict=True):
        pa, pb = pattern.piece(seam.a.piece), pattern.piece(seam.b.piece)
        a = range_points(pa, seam.a) + offsets[pa.name]
        b = range_points(pb, seam.b) + offsets[pb.name]
        ax.plot(a[:, 0], a[:, 1], color=colour, lw=2.5, label=seam.name or None)
        ax.plot(b[:, 0], b[:, 1], color=colour, lw=2.5)
        k = np.unique(np.r_[np.arange(0, min(len(a), len(b)), pairs_every), min(len(a), len(b)) - 1])
        for i in k:
            ax.plot([a[i, 0], b[i, 0]], [a[i, 1], b[i, 1]], color=colour, lw=0.4, alpha=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel("m")
    ax.set_ylabel("m")
    if seams and len(seams) <= MAX_LEGEND:
        ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


NICE_STEPS = (1, 2, 5, 10, 20, 25, 50, 100, 200, 500, 1000)


def label_vertices(piece: Piece, gap: float) -> list[int]:
    """Outline vertices to number so labels stay about `gap` (m) apart: every corner, and every
    k-th vertex (k from 1, 2, 5, 10, ... so that k typical edges span `gap`) not crowding a corner."""
    p = piece.outline
    n = len(p)
    edge = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    typical = float(np.median(edge)) if n else 1.0
    k = next((s for s in NICE_STEPS if s * typical >= gap), NICE_STEPS[-1])
    corners = sorted(set(int(c) % n for c in piece.corners) | {0})
    chosen = list(corners)
    for i in range(0, n, k):
        if i in corners:
            continue
        if np.min(np.linalg.norm(p[chosen] - p[i], axis=1)) >= 0.6 * gap:
            chosen.append(i)
    return sorted(chosen)


def _draw_indices(ax, piece: Piece, offset: np.ndarray, gap: float) -> None:
    """Numbers of `label_vertices` outside the outline (corners bold red), with a dot at each."""
    p = piece.outline
    corners = set(int(c) for c in piece.corners) | {0}
    prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
    tangent = nxt - prev
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])  # outward for a CCW outline
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    for i in label_vertices(piece, gap):
        q = p[i] + offset
        t = q + 0.45 * gap * normal[i]
        corner = i in corners
        ax.plot(q[0], q[1], "o", ms=2.2 if corner else 1.4, color="tab:red" if corner else "0.3", zorder=3)
        ax.text(t[0], t[1], str(i), fontsize=6.5 if corner else 5.5, ha="center", va="center",
                color="tab:red" if corner else "0.25", fontweight="bold" if corner else "normal")


def save_pattern_png(path: str | Path, *args, **kwargs) -> None:
    """`plot_pattern(*args, **kwargs)` written as a PNG."""
    plot_pattern(*args, **kwargs).savefig(path, bbox_inches="tight")
