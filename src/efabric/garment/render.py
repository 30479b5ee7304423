"""Shaded pictures of a dressed avatar (matplotlib, Lambert shading with one directional light)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

VIEWS = {"front": (5.0, -90.0), "side": (5.0, 0.0), "back": (5.0, 90.0)}


def _shade(tris: np.ndarray, base: tuple[float, float, float], light: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    lambert = np.abs(n @ light)  # two-sided: cloth is seen from both sides
    k = (0.25 + 0.75 * lambert)[:, None]
    return np.column_stack([np.clip(k * np.asarray(base), 0, 1), np.ones(len(tris))])


def render_dressed(
    path: str | Path, body: tuple[np.ndarray, np.ndarray], cloth: tuple[np.ndarray, np.ndarray],
    views: tuple[str, ...] = ("front", "side"), title: str = "",
) -> None:
    """Write a PNG with one panel per view of the body (grey) and the cloth (blue)."""
    bv, bf = body
    cv, cf = cloth
    fig = plt.figure(figsize=(4.2 * len(views), 6.0), dpi=110)
    lo = np.minimum(bv.min(axis=0), cv.min(axis=0))
    hi = np.maximum(bv.max(axis=0), cv.max(axis=0))
    centre, half = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    for k, view in enumerate(views):
        elev, azim = VIEWS[view]
        ax = fig.add_subplot(1, len(views), k + 1, projection="3d")
        a, e = np.radians(azim), np.radians(elev)
        eye = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        light = eye + np.array([0.3, 0.0, 0.6])
        light /= np.linalg.norm(light)
        # one collection, so that matplotlib's depth sort orders body and cloth together
        tb, tc = bv[bf], cv[cf]
        colours = np.vstack([_shade(tb, (0.82, 0.78, 0.74), light), _shade(tc, (0.25, 0.42, 0.78), light)])
        ax.add_collection3d(Poly3DCollection(np.concatenate([tb, tc]), facecolors=colours,
                                             edgecolors="none", linewidths=0))
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.view_init(elev=elev, azim=azim)
        ax.set_proj_type("ortho")
        ax.set_axis_off()
        ax.set_title(view)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
