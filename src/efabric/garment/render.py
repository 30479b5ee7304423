"""Shaded pictures of a dressed avatar: orthographic views through a z-buffer, Lambert shading.

The rasteriser is written here (Numba) because the ``renders`` extra (PyVista/VTK) is optional and
not installed by default, and matplotlib's Poly3DCollection sorts whole polygons by their
centroids, so body triangles a few millimetres under the cloth showed through it. Here every
pixel keeps its nearest surface. The 47.5k-triangle GarmentCode body mean_all with 10k cloth
triangles, front and side, took 0.35-0.7 s including the PNG (2 shared cores at load 3, warm Numba
cache; the first call compiles for about 1.5 s).
"""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from efabric.errors import ConfigError  # noqa: E402

# rows: screen right, screen up, towards the viewer (z up, the avatar faces -y, its left is +x)
VIEWS: dict[str, np.ndarray] = {
    "front": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "side": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
    "back": np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
}
BODY_RGB = (0.82, 0.78, 0.74)
CLOTH_RGB = (0.25, 0.42, 0.78)
HEIGHT_PX = 600  # the tallest panel, final pixels
MARGIN_PX = 16  # white border round each panel's content
SUPERSAMPLE = 2  # rendered at this many times the size, then averaged down (anti-aliasing)
OUTLINE_STEP = 0.012  # a depth step between neighbouring pixels, of the scene's size, drawn as an outline
OUTLINE_DARKEN = 0.45
TITLE_PX = 28  # band above the panels for their names
TITLE_MIN_PX = 80  # narrowest panel, so that its name fits
SUPTITLE_PX = 30
TITLE_CHAR_PX = 9  # width kept for each character of the title
DPI = 100


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals; faces with a non-finite corner add nothing."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    fn[~np.isfinite(fn).all(axis=1)] = 0.0
    n = np.column_stack([np.bincount(f.ravel(), weights=np.repeat(fn[:, k], 3), minlength=len(v))
                         for k in range(3)])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


@njit(cache=True)
def _rasterise(tri: np.ndarray, shade: np.ndarray, material: np.ndarray,
               depth: np.ndarray, light: np.ndarray, ids: np.ndarray) -> None:
    """Fill depth/light/ids with the nearest triangle at each pixel centre; tri holds (col, row, depth)."""
    h, w = depth.shape
    for t in range(tri.shape[0]):
        ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
        bx, by, bz = tri[t, 1, 0], tri[t, 1, 1], tri[t, 1, 2]
        cx, cy, cz = tri[t, 2, 0], tri[t, 2, 1], tri[t, 2, 2]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue  # seen edge-on
        inv = 1.0 / area
        c0 = max(int(np.floor(min(ax, bx, cx) - 0.5)), 0)
        c1 = min(int(np.ceil(max(ax, bx, cx) - 0.5)), w - 1)
        r0 = max(int(np.floor(min(ay, by, cy) - 0.5)), 0)
        r1 = min(int(np.ceil(max(ay, by, cy) - 0.5)), h - 1)
        for r in range(r0, r1 + 1):
            py = r + 0.5
            for c in range(c0, c1 + 1):
                px = c + 0.5
                wa = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv
                wb = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv
                wc = 1.0 - wa - wb
                if wa < -1e-9 or wb < -1e-9 or wc < -1e-9:  # shared edges are filled by both sides
                    continue
                z = wa * az + wb * bz + wc * cz
                if z > depth[r, c]:
                    depth[r, c] = z
                    light[r, c] = wa * shade[t, 0] + wb * shade[t, 1] + wc * shade[t, 2]
                    ids[r, c] = material[t]


def _outline(depth: np.ndarray, ids: np.ndarray, step: float) -> np.ndarray:
    """Surface pixels in front of a 4-neighbour by more than step (m), or of another surface than it."""
    mask = np.zeros(depth.shape, dtype=bool)
    cut = (slice(None, -1), slice(1, None))
    for lo, hi in (((cut[0],), (cut[1],)), ((slice(None), cut[0]), (slice(None), cut[1]))):
        for near, far in ((lo, hi), (hi, lo)):
            jump = depth[near] - depth[far]
            mask[near] |= (ids[near] > 0) & ((jump > step) | ((ids[near] != ids[far]) & (jump >= 0.0)))
    return mask


def _project(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]], view: str
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangles in view coordinates (right, up, towards the viewer), their corners' two-sided
    Lambert term 0.25 + 0.75 |n.l| (one light above, right of and behind the viewer), their surface."""
    rot = VIEWS[view]
    light = rot[2] + 0.3 * rot[0] + 0.6 * rot[1]
    light /= np.linalg.norm(light)
    tri, shade, material = [], [], []
    for v, f, normals, surface in parts:
        t = v[f] @ rot.T
        keep = np.isfinite(t).all(axis=(1, 2))  # a diverged vertex leaves a hole, not a failure
        tri.append(t[keep])
        shade.append((0.25 + 0.75 * np.abs(normals @ light))[f][keep])  # two-sided: cloth has two
        material.append(np.full(int(keep.sum()), surface, dtype=np.int8))
    return np.concatenate(tri), np.concatenate(shade), np.concatenate(material)


def _panel(tri: np.ndarray, shade: np.ndarray, material: np.ndarray, scale: float, step: float
           ) -> np.ndarray:
    """The supersampled z-buffer of one view, shaded, outlined and averaged down to RGB."""
    low, high = tri[:, :, :2].min(axis=(0, 1)), tri[:, :, :2].max(axis=(0, 1))
    border = MARGIN_PX * SUPERSAMPLE
    cols, rows = (np.ceil((high - low) * scale / SUPERSAMPLE).astype(int) + 2 * MARGIN_PX) * SUPERSAMPLE
    screen = np.stack([(tri[..., 0] - low[0]) * scale + border, (high[1] - tri[..., 1]) * scale + border,
                       tri[..., 2]], axis=-1)
    depth = np.full((rows, cols), -1e300)
    light = np.ones((rows, cols))
    ids = np.zeros((rows, cols), dtype=np.int8)
    _rasterise(screen, shade, material, depth, light, ids)
    rgb = np.array([(1.0, 1.0, 1.0), BODY_RGB, CLOTH_RGB])[ids] * light[..., None]
    rgb[_outline(depth, ids, step)] *= OUTLINE_DARKEN
    ss = SUPERSAMPLE
    return rgb.reshape(rows // ss, ss, cols // ss, ss, 3).mean(axis=(1, 3))


def render_views(body: tuple[np.ndarray, np.ndarray], cloth: tuple[np.ndarray, np.ndarray],
                 views: tuple[str, ...] = ("front", "side")) -> list[np.ndarray]:
    """One RGB image (floats in [0, 1], white ground) per view, cropped to body and cloth, all at one
    scale: the largest extent in any view spans HEIGHT_PX - 2 MARGIN_PX pixels."""
    if not views or any(v not in VIEWS for v in views):
        raise ConfigError(f"views {list(views)}: each must be one of {', '.join(VIEWS)}")
    parts = []
    for surface, (v, f) in enumerate((body, cloth), start=1):
        v, f = np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64).reshape(-1, 3)
        parts.append((v, f, _vertex_normals(v, f), surface))
    projected = [_project(parts, view) for view in views]
    if not len(projected[0][0]):
        raise ConfigError("nothing to render: the body and the cloth have no finite triangles")
    size = max(float(np.ptp(t[:, :, :2].reshape(-1, 2), axis=0).max()) for t, _, _ in projected) or 1.0
    scale = SUPERSAMPLE * (HEIGHT_PX - 2 * MARGIN_PX) / size  # supersampled pixels per metre
    return [_panel(*p, scale, OUTLINE_STEP * size) for p in projected]


def render_dressed(
    path: str | Path | BinaryIO, body: tuple[np.ndarray, np.ndarray], cloth: tuple[np.ndarray, np.ndarray],
    views: tuple[str, ...] = ("front", "side"), title: str = "",
) -> None:
    """Write a PNG with one panel per view, left to right, of the body (grey) and the cloth (blue)."""
    panels = render_views(body, cloth, views)
    height = max(p.shape[0] for p in panels)
    padded = []
    for p in panels:
        extra = max(height - p.shape[0], 0), max(TITLE_MIN_PX - p.shape[1], 0)
        padded.append(np.pad(p, ((0, extra[0]), (extra[1] // 2, extra[1] - extra[1] // 2), (0, 0)),
                             constant_values=1.0))
    canvas = np.concatenate(padded, axis=1)
    extra = max(TITLE_CHAR_PX * len(title) - canvas.shape[1], 0)
    canvas = np.pad(canvas, ((0, 0), (extra // 2, extra - extra // 2), (0, 0)), constant_values=1.0)
    width = canvas.shape[1]
    top = TITLE_PX + (SUPTITLE_PX if title else 0)
    fig = plt.figure(figsize=(width / DPI, (height + top) / DPI), dpi=DPI)
    ax = fig.add_axes((0.0, 0.0, 1.0, height / (height + top)))
    ax.imshow(canvas, interpolation="none")
    ax.set_axis_off()
    left = extra // 2
    for p, view in zip(padded, views, strict=True):
        fig.text((left + 0.5 * p.shape[1]) / width, (height + 6) / (height + top), view,
                 ha="center", va="bottom", fontsize=12)
        left += p.shape[1]
    if title:
        fig.text(0.5, 1.0 - 6 / (height + top), title, ha="center", va="top", fontsize=12)
    fig.savefig(path, format="png", dpi=DPI)
    plt.close(fig)
